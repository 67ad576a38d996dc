#include "srpose/core/flag_parse.h"

#include <stdexcept>

#include "srpose/core/error.h"

namespace srpose {

int ParseFlagInt(const std::string& flag, const std::string& text) {
  try {
    size_t used = 0;
    const int n = std::stoi(text, &used);
    if (used == text.size()) return n;
  } catch (const std::exception&) {
  }
  throw UsageError("--" + flag + " " + text + ": expected an integer");
}

}  // namespace srpose
