#include "srpose/core/cpu_profile.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <map>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"

namespace srpose {
namespace {

constexpr const char* kProfileVariable = "SRPOSE_CPU_PROFILE";

bool Has(const char* feature) {
#if defined(__x86_64__) && defined(__GNUC__)
  // __builtin_cpu_supports needs a literal; the features srpose's choices depend on.
  const std::string f = feature;
  if (f == "avx2") return __builtin_cpu_supports("avx2");
  if (f == "fma") return __builtin_cpu_supports("fma");
  if (f == "avx512f") return __builtin_cpu_supports("avx512f");
  if (f == "avx512cd") return __builtin_cpu_supports("avx512cd");
  if (f == "avx512bw") return __builtin_cpu_supports("avx512bw");
  if (f == "avx512dq") return __builtin_cpu_supports("avx512dq");
  if (f == "avx512vl") return __builtin_cpu_supports("avx512vl");
  if (f == "avx512vnni") return __builtin_cpu_supports("avx512vnni");
  if (f == "avx512ifma") return __builtin_cpu_supports("avx512ifma");
  if (f == "avx512vbmi") return __builtin_cpu_supports("avx512vbmi");
  if (f == "avx512vbmi2") return __builtin_cpu_supports("avx512vbmi2");
  if (f == "avx512bitalg") return __builtin_cpu_supports("avx512bitalg");
  if (f == "avx512vpopcntdq") return __builtin_cpu_supports("avx512vpopcntdq");
  if (f == "avx512bf16") return __builtin_cpu_supports("avx512bf16");
  if (f == "amx-bf16") return __builtin_cpu_supports("amx-bf16");
#endif
  return false;
}

const std::vector<const char*>& ReportedFeatures() {
  static const std::vector<const char*> features = {
      "avx2",        "fma",          "avx512f",         "avx512cd",   "avx512bw",
      "avx512dq",    "avx512vl",     "avx512vnni",      "avx512ifma", "avx512vbmi",
      "avx512vbmi2", "avx512bitalg", "avx512vpopcntdq", "avx512bf16", "amx-bf16"};
  return features;
}

bool HasAll(std::initializer_list<const char*> features) {
  for (const char* f : features) {
    if (!Has(f)) return false;
  }
  return true;
}

// OpenCV warns on stderr about every disabled feature the CPU lacks, so the list names only
// the AVX-512 groups OpenCV would enable here (its own groupings of the CPUID bits).
std::string OpenCvDisabled(CpuProfile profile) {
  const bool skx = HasAll({"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"});
  const bool clx = skx && Has("avx512vnni");
  const bool cnl = skx && HasAll({"avx512ifma", "avx512vbmi"});
  const bool icl = cnl && HasAll({"avx512vbmi2", "avx512bitalg", "avx512vpopcntdq", "avx512vnni"});
  std::vector<std::string> names;
  if (profile == CpuProfile::kAvx2) {
    if (Has("avx512f")) names.push_back("AVX512F");
    if (HasAll({"avx512f", "avx512cd"})) names.push_back("AVX512-COMMON");
    if (skx) names.push_back("AVX512-SKX");
  }
  if (clx) names.push_back("AVX512-CLX");
  if (cnl) names.push_back("AVX512-CNL");
  if (icl) names.push_back("AVX512-ICL");
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ",") + n;
  return list;
}

// The first processor's /proc/cpuinfo fields (every core reports the same model), read once.
std::map<std::string, std::string> CpuInfo() {
  std::map<std::string, std::string> fields;
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line) && !line.empty();) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string name = line.substr(0, colon);
    name.erase(name.find_last_not_of(" \t") + 1);
    fields[name] = line.substr(std::min(line.size(), colon + 2));
  }
  return fields;
}

int Number(const std::map<std::string, std::string>& info, const std::string& key) {
  const auto it = info.find(key);
  return it == info.end() ? 0 : std::atoi(it->second.c_str());
}

std::string OneDnnIsa() {
  using GetIsa = int (*)();
  using IsaName = const char* (*)(int);
  const auto get = reinterpret_cast<GetIsa>(dlsym(RTLD_DEFAULT, "dnnl_get_effective_cpu_isa"));
  const auto name = reinterpret_cast<IsaName>(dlsym(RTLD_DEFAULT, "dnnl_cpu_isa2str"));
  if (!get || !name) return "";
  const char* s = name(get());
  return s ? s : "";
}

std::string OpenBlasCore() {
  using CoreName = char* (*)();
  const auto get = reinterpret_cast<CoreName>(dlsym(RTLD_DEFAULT, "openblas_get_corename"));
  const char* s = get ? get() : nullptr;
  return s ? s : "";
}

}  // namespace

CpuProfile ParseCpuProfile(const std::string& name, const std::string& key) {
  if (name == "native") return CpuProfile::kNative;
  if (name == "avx512") return CpuProfile::kAvx512;
  if (name == "avx2") return CpuProfile::kAvx2;
  throw ConfigError(key, "must be native, avx512 or avx2 (got '" + name + "')");
}

std::string CpuProfileName(CpuProfile profile) {
  switch (profile) {
    case CpuProfile::kAvx512:
      return "avx512";
    case CpuProfile::kAvx2:
      return "avx2";
    case CpuProfile::kNative:
      break;
  }
  return "native";
}

CpuProfile ActiveCpuProfile() {
  const char* value = std::getenv(kProfileVariable);
  return value && *value ? ParseCpuProfile(value, kProfileVariable) : CpuProfile::kNative;
}

std::vector<std::pair<std::string, std::string>> CpuProfileEnvironment(CpuProfile profile) {
  if (profile == CpuProfile::kNative) return {};
  const bool avx2 = profile == CpuProfile::kAvx2;
  std::vector<std::pair<std::string, std::string>> env = {
      {"ATEN_CPU_CAPABILITY", avx2 ? "avx2" : "avx512"},
      {"ONEDNN_MAX_CPU_ISA", avx2 ? "AVX2" : "AVX512_CORE"},
      {"OPENBLAS_CORETYPE", avx2 ? "Haswell" : "SkylakeX"},
  };
  const std::string opencv = OpenCvDisabled(profile);
  if (!opencv.empty()) env.emplace_back("OPENCV_CPU_DISABLE", opencv);
  return env;
}

void CheckCpuRunsProfile(CpuProfile profile) {
  const bool runs = profile == CpuProfile::kNative ||
                    (profile == CpuProfile::kAvx2 && CpuHasAvx2Fma()) ||
                    (profile == CpuProfile::kAvx512 &&
                     HasAll({"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"}));
  SRPOSE_CHECK(runs, kProfileVariable, "=", CpuProfileName(profile), ": this CPU (",
               CpuInfo()["model name"], ") lacks ",
               profile == CpuProfile::kAvx2 ? "AVX2 or FMA" : "AVX-512 F/CD/BW/DQ/VL");
}

void EnterProcessEnvironment(char** argv) {
  const CpuProfile profile = ActiveCpuProfile();
  CheckCpuRunsProfile(profile);
  bool changed = false;
  for (const auto& [name, value] : LibraryEnvironment()) {
    if (std::getenv(name.c_str())) continue;  // the user's own setting stands
    setenv(name.c_str(), value.c_str(), 1);
    changed = true;
  }
  for (const auto& [name, value] : CpuProfileEnvironment(profile)) {
    const char* current = std::getenv(name.c_str());
    if (current && value == current) continue;
    setenv(name.c_str(), value.c_str(), 1);
    changed = true;
  }
  if (changed) execv("/proc/self/exe", argv);  // returns only when exec failed
}

bool CpuProfileAllowsBf16() {
  return ActiveCpuProfile() == CpuProfile::kNative && Has("avx512bf16");
}

bool CpuHasAvx2Fma() { return HasAll({"avx2", "fma"}); }

bool CpuProfileAllowsAvx512() {
  return ActiveCpuProfile() != CpuProfile::kAvx2 &&
         HasAll({"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"});
}

CpuReport ReadCpuReport() {
  CpuReport r;
  std::map<std::string, std::string> info = CpuInfo();
  r.model = info["model name"];
  r.vendor = info["vendor_id"];
  r.family = Number(info, "cpu family");
  r.model_number = Number(info, "model");
  r.stepping = Number(info, "stepping");
  for (const char* f : ReportedFeatures()) {
    if (Has(f)) r.isa.push_back(f);
  }
  r.profile = CpuProfileName(ActiveCpuProfile());
  r.native_bf16 = CpuProfileAllowsBf16();
  const char* aten = std::getenv("ATEN_CPU_CAPABILITY");
  r.aten = aten ? aten : "";
  r.onednn = OneDnnIsa();
  r.openblas = OpenBlasCore();
  return r;
}

}  // namespace srpose
