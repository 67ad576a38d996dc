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

#if SRPOSE_TORCH_AT_LEAST(2, 9)
// torch >= 2.9 replaces allow_tf32 / float32_matmul_precision (deprecated, with a warning
// on every call) by one precision per backend and operation.
using at::Float32Backend;
using at::Float32Op;
using at::Float32Precision;

namespace {

Float32Precision CudaPrecision(Float32Op op) {
  return at::globalContext().float32Precision(Float32Backend::CUDA, op);
}
void SetCudaPrecision(Float32Op op, Float32Precision p) {
  at::globalContext().setFloat32Precision(Float32Backend::CUDA, op, p);
}

}  // namespace

ScopedMatmulPrecision::ScopedMatmulPrecision(Precision precision, const torch::Device& device) {
  if (!device.is_cuda()) return;
  active_ = true;
  cudnn_tf32_ = CudaPrecision(Float32Op::CONV) == Float32Precision::TF32;
  cublas_tf32_ = CudaPrecision(Float32Op::MATMUL) == Float32Precision::TF32;
  const auto p = precision != Precision::kFp32 ? Float32Precision::TF32 : Float32Precision::IEEE;
  SetCudaPrecision(Float32Op::CONV, p);
  SetCudaPrecision(Float32Op::MATMUL, p);
}

ScopedMatmulPrecision::~ScopedMatmulPrecision() {
  if (!active_) return;
  const auto of = [](bool tf32) { return tf32 ? Float32Precision::TF32 : Float32Precision::IEEE; };
  SetCudaPrecision(Float32Op::CONV, of(cudnn_tf32_));
  SetCudaPrecision(Float32Op::MATMUL, of(cublas_tf32_));
}

std::string CudaFloat32Precision() {
  const auto name = [](bool tf32) { return tf32 ? "tf32" : "ieee"; };
  return std::string("matmul ") + name(CudaPrecision(Float32Op::MATMUL) == Float32Precision::TF32) +
         ", conv " + name(CudaPrecision(Float32Op::CONV) == Float32Precision::TF32);
}
#else
ScopedMatmulPrecision::ScopedMatmulPrecision(Precision precision, const torch::Device& device) {
  if (!device.is_cuda()) return;
  auto& context = at::globalContext();
  active_ = true;
  cudnn_tf32_ = context.allowTF32CuDNN();
  cublas_tf32_ = context.allowTF32CuBLAS();
  const bool tf32 = precision != Precision::kFp32;
  context.setAllowTF32CuDNN(tf32);
  context.setAllowTF32CuBLAS(tf32);
}

ScopedMatmulPrecision::~ScopedMatmulPrecision() {
  if (!active_) return;
  auto& context = at::globalContext();
  context.setAllowTF32CuDNN(cudnn_tf32_);
  context.setAllowTF32CuBLAS(cublas_tf32_);
}

std::string CudaFloat32Precision() {
  const auto& context = at::globalContext();
  return std::string("matmul ") + (context.allowTF32CuBLAS() ? "tf32" : "ieee") + ", conv " +
         (context.allowTF32CuDNN() ? "tf32" : "ieee");
}
#endif

}  // namespace srpose
