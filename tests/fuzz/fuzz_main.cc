// libFuzzer driver of one target (SRPOSE_FUZZ_TARGET, e.g. "npz"): any exception other
// than srpose::Error escapes and aborts, which libFuzzer records as a crash.
#include <cstdint>

#include "fuzz/fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const srpose::fuzz::Entry entry = srpose::fuzz::Targets().at(SRPOSE_FUZZ_TARGET);
  srpose::fuzz::Accepts(entry, data, size);
  return 0;
}
