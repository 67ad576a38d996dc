#include "srpose/core/precision.h"

#include <ATen/Context.h>
#include <ATen/autocast_mode.h>

#include "srpose/core/config.h"
#include "srpose/core/cpu_profile.h"
#include "srpose/core/error.h"
#include "srpose/core/torch_compat.h"

namespace srpose {

Precision ParsePrecision(const std::string& name, const std::string& key) {
  if (name == "fp32") return Precision::kFp32;
  if (name == "tf32") return Precision::kTf32;
  if (name == "bf16") return Precision::kBf16;
  throw ConfigError(key, "must be fp32, tf32 or bf16 (got '" + name + "')");
}

std::string PrecisionName(Precision precision) {
  switch (precision) {
    case Precision::kTf32:
      return "tf32";
    case Precision::kBf16:
      return "bf16";
    case Precision::kFp32:
      break;
  }
  return "fp32";
}

bool CpuHasBf16() { return CpuProfileAllowsBf16(); }

void CheckPrecision(Precision precision, const torch::Device& device, const std::string& key,
                    bool cpu_has_bf16) {
  if (precision != Precision::kBf16 || !device.is_cpu() || cpu_has_bf16) return;
  const CpuProfile profile = ActiveCpuProfile();
  throw ConfigError(key, "bf16 needs a CPU with AVX512_BF16 (" +
                             (profile == CpuProfile::kNative
                                  ? std::string("this one would emulate it, slower than fp32")
                                  : "SRPOSE_CPU_PROFILE=" + CpuProfileName(profile) +
                                        " runs as a CPU without it") +
                             "); use fp32 here");
}

torch::Tensor AtLeastFloat32(const torch::Tensor& t) {
  const auto type = t.scalar_type();
  return type == torch::kBFloat16 || type == torch::kHalf ? t.to(torch::kFloat32) : t;
}

AutocastState AutocastState::Current() {
  AutocastState s;
  s.cpu = AutocastEnabled(at::kCPU);
  s.cuda = AutocastEnabled(at::kCUDA);
  s.cpu_dtype = AutocastDtype(at::kCPU);
  s.cuda_dtype = AutocastDtype(at::kCUDA);
  return s;
}

AutocastState AutocastState::For(Precision precision, at::DeviceType type) {
  AutocastState s;
  if (precision != Precision::kBf16) return s;
  (type == at::kCUDA ? s.cuda : s.cpu) = true;
  return s;
}

namespace {

const char* MatmulPrecisionName(at::Float32MatmulPrecision p) {
  switch (p) {
    case at::Float32MatmulPrecision::HIGH:
      return "high";
    case at::Float32MatmulPrecision::MEDIUM:
      return "medium";
    case at::Float32MatmulPrecision::HIGHEST:
      break;
  }
  return "highest";
}

void Apply(const AutocastState& s) {
  SetAutocastEnabled(at::kCPU, s.cpu);
  SetAutocastEnabled(at::kCUDA, s.cuda);
  SetAutocastDtype(at::kCPU, s.cpu_dtype);
  SetAutocastDtype(at::kCUDA, s.cuda_dtype);
}

}  // namespace

ScopedAutocast::ScopedAutocast(const AutocastState& state) : previous_(AutocastState::Current()) {
  nested_ = state.any();
  if (nested_) at::autocast::increment_nesting();
  Apply(state);
}

ScopedAutocast::~ScopedAutocast() {
  Apply(previous_);
  if (nested_ && at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
}

ScopedMatmulPrecision::ScopedMatmulPrecision(Precision precision, const torch::Device& device) {
  if (!device.is_cuda()) return;
  auto& context = at::globalContext();
  active_ = true;
  cudnn_tf32_ = context.allowTF32CuDNN();
  matmul_ = context.float32MatmulPrecision();
  const bool tf32 = precision != Precision::kFp32;
  context.setAllowTF32CuDNN(tf32);
  context.setFloat32MatmulPrecision(tf32 ? "high" : "highest");
}

ScopedMatmulPrecision::~ScopedMatmulPrecision() {
  if (!active_) return;
  auto& context = at::globalContext();
  context.setAllowTF32CuDNN(cudnn_tf32_);
  context.setFloat32MatmulPrecision(MatmulPrecisionName(matmul_));
}

}  // namespace srpose
