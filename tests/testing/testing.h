// Test helpers: fixture locations, tensor comparison with tolerances, reseeding.
#pragma once

#include <gtest/gtest.h>
#include <torch/types.h>

#include <string>

namespace srpose::testing {

// ../shared (SRPOSE_SHARED_DIR) and the build folder (SRPOSE_BUILD_DIR) as set by ctest.
std::string SharedDir();
std::string ReferencePath(const std::string& name);  // SharedDir()/reference/name
std::string BuildDir();
std::string SourceDir();
// A fresh empty folder for this test under the system temp dir.
std::string TempDir();

// Seeds torch and returns a seed derived from the suite seed (SRPOSE_TEST_SEED, default 0)
// and the current test name, so a failure replays with the same SRPOSE_TEST_SEED.
uint64_t ReseedForTest();

// Max |a - b| (both moved to CPU float64).
double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b);

// Runs a shell command, returns its exit status; stdout/stderr captured into *out.
int RunCommand(const std::string& command, std::string* out);
// build/srpose
std::string SrposeBinary();
// Converts the reference parity_small.ckpt (released format) into the native checkpoint
// `path` with scripts/convert_official_checkpoint.py; returns its exit status, its output
// in *out.
int ConvertParityCheckpoint(const std::string& path, std::string* out);

}  // namespace srpose::testing
