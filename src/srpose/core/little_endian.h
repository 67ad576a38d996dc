// Little-endian integers in byte strings: the zip container and the .npy header share them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace srpose {

inline uint16_t LittleU16(const std::string& b, size_t at) {
  return static_cast<uint16_t>(static_cast<uint8_t>(b[at]) | static_cast<uint8_t>(b[at + 1]) << 8);
}
inline uint32_t LittleU32(const std::string& b, size_t at) {
  return static_cast<uint32_t>(LittleU16(b, at)) | static_cast<uint32_t>(LittleU16(b, at + 2))
                                                       << 16;
}
inline uint64_t LittleU64(const std::string& b, size_t at) {
  return static_cast<uint64_t>(LittleU32(b, at)) | static_cast<uint64_t>(LittleU32(b, at + 4))
                                                       << 32;
}
inline void PutLittle16(std::string* b, uint16_t v) {
  b->push_back(static_cast<char>(v & 0xff));
  b->push_back(static_cast<char>(v >> 8));
}
inline void PutLittle32(std::string* b, uint32_t v) {
  PutLittle16(b, static_cast<uint16_t>(v & 0xffff));
  PutLittle16(b, static_cast<uint16_t>(v >> 16));
}

}  // namespace srpose
