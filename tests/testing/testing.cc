#include "testing/testing.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "srpose/core/cpu_profile.h"

namespace srpose::testing {

namespace fs = std::filesystem;

namespace {
std::string Env(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}
}  // namespace

// Defaults compiled in by tests/CMakeLists.txt; the environment overrides them.
std::string DataDir() { return Env("SRPOSE_TEST_DATA_DIR", SourceDir() + "/tests/data"); }
std::string DataPath(const std::string& name) { return DataDir() + "/" + name; }
std::string BuildDir() { return Env("SRPOSE_BUILD_DIR", SRPOSE_DEFAULT_BUILD_DIR); }
std::string SourceDir() { return Env("SRPOSE_SOURCE_DIR", SRPOSE_DEFAULT_SOURCE_DIR); }
std::string SrposeBinary() { return BuildDir() + "/srpose"; }

int ConvertParityCheckpoint(const std::string& path, std::string* out) {
  return RunCommand("/usr/bin/python3 " + SourceDir() + "/scripts/convert_official_checkpoint.py " +
                        DataPath("parity_small.ckpt") + " " + path,
                    out);
}

std::string TempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "test";
  for (auto& c : name) {
    if (c == '/') c = '_';
  }
  const fs::path dir =
      fs::temp_directory_path() / ("srpose_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

uint64_t TestSeed() {
  const uint64_t suite = std::stoull(Env("SRPOSE_TEST_SEED", "0"));
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "";
  uint64_t hash = 0xcbf29ce484222325ull;  // FNV-1a 64
  for (const unsigned char c : name) hash = (hash ^ c) * 0x100000001b3ull;
  return suite ^ hash;
}

void ReseedTorch() { torch::manual_seed(TestSeed()); }

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a.to(torch::kCPU, torch::kFloat64) - b.to(torch::kCPU, torch::kFloat64))
      .abs()
      .max()
      .item<double>();
}

int RunCommand(const std::string& command, std::string* out) {
  std::array<char, 4096> buffer;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  out->clear();
  size_t n;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) out->append(buffer.data(), n);
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(addr);
  EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  EXPECT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  ::close(fd);
  return ntohs(addr.sin_port);
}

void ExpectBf16Refused(const std::function<void()>& bf16_path) {
  try {
    bf16_path();
    ADD_FAILURE() << "bf16 ran on a CPU without native bf16 instead of being refused";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("bf16 needs a CPU with AVX512_BF16"), std::string::npos)
        << e.what();
  }
}

std::string NoNativeBf16Reason() {
  const CpuProfile profile = ActiveCpuProfile();
  return profile == CpuProfile::kNative
             ? "this CPU has no AVX512_BF16: bf16 is refused (tested), its accuracy not measured"
             : "SRPOSE_CPU_PROFILE=" + CpuProfileName(profile) +
                   " hides AVX512_BF16: bf16 is refused (tested), its accuracy not measured";
}

}  // namespace srpose::testing
