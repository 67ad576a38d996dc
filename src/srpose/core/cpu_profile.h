// The CPU class srpose and the libraries under it run as (SRPOSE_CPU_PROFILE), and what this
// CPU is. The project meets CPUs of several classes (AVX2-only laptops and servers, AVX-512
// servers, AVX-512 BF16 / AMX ones), and each library picks its kernels from the CPU at
// start-up; a profile caps every one of them at a class, so that one machine runs the code
// paths of a lesser one:
//   native  nothing capped (the default);
//   avx512  AVX-512 (F, CD, BW, DQ, VL) without BF16, VNNI or AMX: a Skylake-SP server;
//   avx2    AVX2 + FMA without AVX-512: a Zen 3 server or most laptops.
// The caps are environment variables the libraries read when they load (OpenBLAS and OpenCV
// before main), so EnterProcessEnvironment sets them and re-executes the program once.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace srpose {

enum class CpuProfile { kNative, kAvx512, kAvx2 };

// "native", "avx512" or "avx2"; anything else throws ConfigError naming `key`.
CpuProfile ParseCpuProfile(const std::string& name, const std::string& key);
std::string CpuProfileName(CpuProfile profile);

// SRPOSE_CPU_PROFILE (native when unset); a bad value throws ConfigError naming it.
CpuProfile ActiveCpuProfile();

// The variables that cap ATen (ATEN_CPU_CAPABILITY), oneDNN (ONEDNN_MAX_CPU_ISA), OpenBLAS
// (OPENBLAS_CORETYPE) and OpenCV (OPENCV_CPU_DISABLE) at `profile`; none for native.
std::vector<std::pair<std::string, std::string>> CpuProfileEnvironment(CpuProfile profile);

// Throws Error when this CPU lacks an instruction set `profile` needs (OpenBLAS would run
// kernels the CPU cannot execute).
void CheckCpuRunsProfile(CpuProfile profile);

// Called first in main: sets the thread policy (runtime.h) and the active profile's caps
// where the environment lacks them and re-executes the program once; returns when nothing
// needed changing (or exec failed). Throws ConfigError for a bad SRPOSE_CPU_PROFILE and
// Error for a profile this CPU cannot run.
void EnterProcessEnvironment(char** argv);

// What this CPU is, and what the libraries run on it in this process.
struct CpuReport {
  std::string model;   // /proc/cpuinfo "model name"
  std::string vendor;  // GenuineIntel, AuthenticAMD, ...
  int family = 0, model_number = 0, stepping = 0;
  std::vector<std::string> isa;  // the features srpose's choices depend on, that it has
  std::string profile;           // the active SRPOSE_CPU_PROFILE
  bool native_bf16 = false;      // CpuHasBf16 (core/precision.h): the bf16 gate
  std::string aten;              // ATEN_CPU_CAPABILITY as set ("" = ATen's own choice)
  std::string onednn;            // oneDNN's effective ISA ("" when oneDNN is not loaded)
  std::string openblas;          // OpenBLAS's core ("" when the BLAS is not OpenBLAS)
};

CpuReport ReadCpuReport();

// Whether the CPU has AVX-512 BF16 dot products and the active profile allows them.
bool CpuProfileAllowsBf16();
// Whether the CPU has AVX2 and FMA (every profile allows them: avx2 is the lowest class).
bool CpuHasAvx2Fma();
// Whether the CPU has AVX-512 (F, CD, BW, DQ, VL) and the active profile allows it: the
// kernel choices that were measured to differ between the classes (features/options.h
// detector.cpu_conv) read it.
bool CpuProfileAllowsAvx512();

}  // namespace srpose
