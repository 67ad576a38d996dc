// Fuzz entry points shared by the libFuzzer binaries (fuzz_main.cc, built with
// -DSRPOSE_FUZZ=ON by scripts/fuzz.sh) and the corpus replay test (corpus_test.cc, built by
// every compiler): each takes the bytes of one input file, feeds them to one parser and
// lets only srpose::Error escape as "refused"; anything else (another exception, a crash,
// a sanitizer report) is a bug.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace srpose::fuzz {

using Entry = void (*)(const uint8_t* data, size_t size);

// Target name (the folder of tests/fuzz/corpus/) -> entry point.
const std::map<std::string, Entry>& Targets();

// The valid COLMAP binary model the colmap_binary target starts from (its seeds).
std::vector<std::string> ColmapBinaryModel();

// Runs `entry` on the bytes; returns false when it refused them with srpose::Error.
bool Accepts(Entry entry, const uint8_t* data, size_t size);

}  // namespace srpose::fuzz
