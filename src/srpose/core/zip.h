// A small ZIP archive writer and reader (PKWARE APPNOTE subset), shared by the npz format
// and the map-free submission.
//
// Writer: members stored (method 0) or deflated (method 8), no directories, no extra
// fields, DOS date 1980-01-01, CRC-32 of the uncompressed data, archives under 4 GiB.
// Reader: stored or deflated members, zip64 sizes and offsets, CRC-checked; encrypted
// members and other methods are refused with the archive, the member and the reason.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace srpose {

struct ZipMember {
  std::string name;     // path inside the archive, '/'-separated
  std::string data;     // uncompressed bytes
  uint16_t method = 0;  // reader only: 0 stored, 8 deflate
};

// Members in the given order; compress = deflate every member.
std::string SerializeZip(const std::vector<ZipMember>& members, bool compress);
// `name` names the archive in messages; `format` completes "not <format>" (e.g. "an npz").
std::vector<ZipMember> ParseZip(const std::string& bytes, const std::string& name,
                                const std::string& format = "a zip archive");

std::vector<ZipMember> ReadZip(const std::string& path);
// Atomic: written to a temporary file in the same folder, then renamed.
void WriteZip(const std::string& path, const std::vector<ZipMember>& members, bool compress);

}  // namespace srpose
