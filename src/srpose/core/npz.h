// Our own .npy / .npz reader and writer (the numpy format, version 1.0-3.0).
//
// Supported: little- and big-endian bool, int8-64, uint8-64, float32/64, C and Fortran
// order; zip members stored or deflated (zlib), zip64 sizes, CRC-checked. Anything else
// (structured dtypes, pickled objects, encrypted members) is refused with the file, the
// member and the reason.
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace srpose {

enum class NpyType { kBool, kInt8, kInt16, kInt32, kInt64, kUInt8, kUInt16, kUInt32, kUInt64,
                     kFloat32, kFloat64 };

// One array, always held in C order and native (little-endian) byte order.
struct NpyArray {
  NpyType type = NpyType::kFloat32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> data;

  int64_t numel() const;
  std::string ShapeString() const;  // "[1, 300, 2]"
};

using NpzArrays = std::map<std::string, NpyArray>;

int ItemSize(NpyType type);
const char* TypeName(NpyType type);  // numpy name: "float32", ...

// `name` appears in error messages (e.g. "feats.npz:keypoints0").
NpyArray ParseNpy(const std::string& bytes, const std::string& name);
std::string SerializeNpy(const NpyArray& array);
NpzArrays ParseNpz(const std::string& bytes, const std::string& name);
std::string SerializeNpz(const NpzArrays& arrays, bool compress);

NpyArray ReadNpy(const std::string& path);
NpzArrays ReadNpz(const std::string& path);
// Atomic: written to a temporary file in the same folder, then renamed.
void WriteNpz(const std::string& path, const NpzArrays& arrays, bool compress = false);

// Tensor conversion. uint16/uint32 widen to int32/int64 (LibTorch has no such types);
// uint64 values above INT64_MAX are refused.
torch::Tensor ToTensor(const NpyArray& array, const std::string& name);
NpyArray FromTensor(const torch::Tensor& tensor);

// Looks up `key` in an npz, refusing a missing member with the file name and the keys present.
const NpyArray& Member(const NpzArrays& arrays, const std::string& key, const std::string& file);

}  // namespace srpose
