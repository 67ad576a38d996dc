// Numeric precision of training and inference (trainer.precision, --precision):
//   fp32  every operation in float32 (CUDA: TF32 off for cuBLAS and cuDNN);
//   tf32  CUDA matmuls and convolutions on TF32 tensor cores, the rest in float32 (on the
//         CPU it is fp32: the CPU has no TF32);
//   bf16  autocast: matmuls and convolutions in bfloat16, weights, optimizer state and the
//         parts the model keeps in float32 (prior, softmax, pooling, pose head, losses) in
//         float32, as the released training's "bf16-mixed" (TF32 for the rest on CUDA).
#pragma once

#include <torch/types.h>

#include <string>

namespace srpose {

enum class Precision { kFp32, kTf32, kBf16 };

// "fp32", "tf32" or "bf16"; anything else throws ConfigError naming `key`.
Precision ParsePrecision(const std::string& name, const std::string& key);
std::string PrecisionName(Precision precision);

// Whether this CPU computes bfloat16 dot products natively (AVX512_BF16; AMX-BF16 CPUs have
// it too) and the CPU profile (cpu_profile.h) lets srpose use them.
bool CpuHasBf16();

// Refuses what cannot run with one line naming `key`: bf16 on a CPU without native bf16
// (it would be emulated, slower than fp32).
void CheckPrecision(Precision precision, const torch::Device& device, const std::string& key,
                    bool cpu_has_bf16 = CpuHasBf16());

// Where bf16 would hurt (a softmax's logits, a sum over thousands of terms): bf16 and half
// tensors in float32, the others (float32, the tests' float64) as they are.
torch::Tensor AtLeastFloat32(const torch::Tensor& t);

// The calling thread's autocast switches (per device type) and dtypes.
struct AutocastState {
  bool cpu = false, cuda = false;
  at::ScalarType cpu_dtype = at::kBFloat16, cuda_dtype = at::kBFloat16;

  static AutocastState Current();
  // bf16 autocast on `type` for kBf16; all off otherwise.
  static AutocastState For(Precision precision, at::DeviceType type);
  bool any() const { return cpu || cuda; }
};

// Sets an autocast state for the scope's lifetime and restores the previous one; leaving
// the outermost enabled scope frees the cached bf16 copies of the weights (as
// torch.autocast does). ScopedAutocast(AutocastState{}) turns autocast off: for the parts
// kept in float32.
class ScopedAutocast {
 public:
  explicit ScopedAutocast(const AutocastState& state);
  ~ScopedAutocast();
  ScopedAutocast(const ScopedAutocast&) = delete;
  ScopedAutocast& operator=(const ScopedAutocast&) = delete;

 private:
  AutocastState previous_;
  bool nested_ = false;
};

// The process-wide float32 matmul / convolution precision `precision` asks for on
// `device` (TF32 switches on CUDA; nothing on the CPU), restored when the scope ends.
// LibTorch has no per-thread switch: whatever else runs on CUDA meanwhile (a loader
// thread's detector) computes at it too, which is why a CUDA detector's fingerprint records
// CudaFloat32Precision().
class ScopedMatmulPrecision {
 public:
  ScopedMatmulPrecision(Precision precision, const torch::Device& device);
  ~ScopedMatmulPrecision();
  ScopedMatmulPrecision(const ScopedMatmulPrecision&) = delete;
  ScopedMatmulPrecision& operator=(const ScopedMatmulPrecision&) = delete;

 private:
  bool active_ = false;
  bool cudnn_tf32_ = true;
  bool cublas_tf32_ = false;
};

// The CUDA float32 precision in force now, e.g. "matmul ieee, conv tf32".
std::string CudaFloat32Precision();

}  // namespace srpose
