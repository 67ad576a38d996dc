#include "srpose/core/zip.h"

#include <zlib.h>

#include <algorithm>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/little_endian.h"

namespace srpose {
namespace {

// True when bytes [at, at + n) lie inside b, without overflowing on hostile offsets.
bool Fits(const std::string& b, uint64_t at, uint64_t n) {
  return at <= b.size() && n <= b.size() - at;
}

uint32_t Crc32(const std::string& data) {
  return static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(data.data()), static_cast<uInt>(data.size())));
}

// Deflate expands at most ~1032:1, so a larger claimed size is a lie (and an allocation).
constexpr uint64_t kMaxDeflateRatio = 1032;

std::string Inflate(const std::string& data, uint64_t size, const std::string& name) {
  SRPOSE_CHECK(size <= data.size() * kMaxDeflateRatio + 64, name, ": zip member claims ", size,
               " bytes from ", data.size(), " compressed (corrupt file)");
  std::string out(size, '\0');
  z_stream zs{};
  SRPOSE_CHECK(inflateInit2(&zs, -MAX_WBITS) == Z_OK, name, ": zlib init failed");
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = static_cast<uInt>(data.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  const int rc = inflate(&zs, Z_FINISH);
  inflateEnd(&zs);
  SRPOSE_CHECK(rc == Z_STREAM_END && zs.total_out == size, name,
               ": corrupt deflate data in zip member");
  return out;
}

std::string Deflate(const std::string& data) {
  z_stream zs{};
  deflateInit2(&zs, Z_DEFAULT_COMPRESSION, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
  std::string out(deflateBound(&zs, data.size()), '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = static_cast<uInt>(data.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

struct ZipEntry {
  std::string name;
  uint16_t method = 0;
  uint16_t flags = 0;
  uint32_t crc = 0;
  uint64_t compressed = 0;
  uint64_t size = 0;
  uint64_t offset = 0;
};

// Reads the zip64 extended-information extra field for the values saturated at 0xFFFFFFFF.
void ReadZip64Extra(const std::string& b, size_t at, size_t len, ZipEntry* e) {
  size_t pos = at;
  while (pos + 4 <= at + len) {
    const uint16_t id = LittleU16(b, pos);
    const uint16_t size = LittleU16(b, pos + 2);
    size_t field = pos + 4;
    const size_t end = std::min(pos + 4 + size, at + len);  // a field never reads past the extra
    if (id == 0x0001) {
      if (e->size == 0xffffffffu && field + 8 <= end) e->size = LittleU64(b, field), field += 8;
      if (e->compressed == 0xffffffffu && field + 8 <= end)
        e->compressed = LittleU64(b, field), field += 8;
      if (e->offset == 0xffffffffu && field + 8 <= end) e->offset = LittleU64(b, field);
    }
    pos += 4 + size;
  }
}

// Offset of the end-of-central-directory record, searched backwards over the comment.
size_t FindEndRecord(const std::string& b, const std::string& name, const std::string& format) {
  SRPOSE_CHECK(b.size() >= 22, name, ": not ", format, " (too short to be a zip archive)");
  const size_t lowest = b.size() > 22 + 65535 ? b.size() - 22 - 65535 : 0;
  for (size_t pos = b.size() - 22 + 1; pos-- > lowest;) {
    if (LittleU32(b, pos) == 0x06054b50) return pos;
  }
  SRPOSE_FAIL(name, ": not ", format, " (no zip end record; truncated or not a zip file)");
}

std::vector<ZipEntry> ReadCentralDirectory(const std::string& b, const std::string& name,
                                           const std::string& format) {
  const size_t eocd = FindEndRecord(b, name, format);
  uint64_t count = LittleU16(b, eocd + 10);
  uint64_t dir_offset = LittleU32(b, eocd + 16);
  if ((count == 0xffff || dir_offset == 0xffffffffu) && eocd >= 20 &&
      LittleU32(b, eocd - 20) == 0x07064b50) {
    const uint64_t z64 = LittleU64(b, eocd - 12);
    SRPOSE_CHECK(Fits(b, z64, 56) && LittleU32(b, z64) == 0x06064b50, name, ": bad zip64 record");
    count = LittleU64(b, z64 + 32);
    dir_offset = LittleU64(b, z64 + 48);
  }
  std::vector<ZipEntry> entries;
  uint64_t pos = dir_offset;
  for (uint64_t i = 0; i < count; ++i) {
    SRPOSE_CHECK(Fits(b, pos, 46) && LittleU32(b, pos) == 0x02014b50, name,
                 ": corrupt zip central directory");
    ZipEntry e;
    e.flags = LittleU16(b, pos + 8);
    e.method = LittleU16(b, pos + 10);
    e.crc = LittleU32(b, pos + 16);
    e.compressed = LittleU32(b, pos + 20);
    e.size = LittleU32(b, pos + 24);
    const uint16_t name_len = LittleU16(b, pos + 28);
    const uint16_t extra_len = LittleU16(b, pos + 30);
    const uint16_t comment_len = LittleU16(b, pos + 32);
    e.offset = LittleU32(b, pos + 42);
    SRPOSE_CHECK(Fits(b, pos + 46, name_len + extra_len), name, ": corrupt zip central directory");
    e.name = b.substr(pos + 46, name_len);
    ReadZip64Extra(b, pos + 46 + name_len, extra_len, &e);
    entries.push_back(e);
    pos += 46 + name_len + extra_len + comment_len;
  }
  return entries;
}

std::string MemberBytes(const std::string& b, const ZipEntry& e, const std::string& name) {
  const std::string where = name + ":" + e.name;
  SRPOSE_CHECK((e.flags & 1) == 0, where, ": encrypted zip members are not supported");
  SRPOSE_CHECK(Fits(b, e.offset, 30) && LittleU32(b, e.offset) == 0x04034b50, where,
               ": corrupt zip local header (truncated file?)");
  const uint64_t data_at =
      e.offset + 30 + LittleU16(b, e.offset + 26) + LittleU16(b, e.offset + 28);
  SRPOSE_CHECK(Fits(b, data_at, e.compressed), where, ": member data truncated");
  const std::string raw = b.substr(data_at, e.compressed);
  std::string data;
  if (e.method == 0) {
    SRPOSE_CHECK(e.compressed == e.size, where, ": stored member size mismatch");
    data = raw;
  } else if (e.method == 8) {
    data = Inflate(raw, e.size, where);
  } else {
    SRPOSE_FAIL(where, ": zip compression method ", e.method,
                " is not supported (stored or deflate)");
  }
  SRPOSE_CHECK(Crc32(data) == e.crc, where, ": CRC mismatch (corrupt file)");
  return data;
}

// The fields shared by the local header and the central directory entry.
void PutCommonHeader(std::string* b, uint16_t method, uint32_t crc, size_t stored, size_t size,
                     size_t name_len) {
  PutLittle16(b, 20);  // version needed
  PutLittle16(b, 0);   // flags
  PutLittle16(b, method);
  PutLittle16(b, 0);     // time
  PutLittle16(b, 0x21);  // date: 1980-01-01
  PutLittle32(b, crc);
  PutLittle32(b, static_cast<uint32_t>(stored));
  PutLittle32(b, static_cast<uint32_t>(size));
  PutLittle16(b, static_cast<uint16_t>(name_len));
  PutLittle16(b, 0);  // extra
}

}  // namespace

std::string SerializeZip(const std::vector<ZipMember>& members, bool compress) {
  SRPOSE_CHECK(members.size() < 0xffff, "zip writer: too many members (", members.size(), ")");
  std::string out, central;
  for (const auto& member : members) {
    SRPOSE_CHECK(!member.name.empty() && member.name.size() < 0xffff,
                 "zip writer: bad member name '", member.name, "'");
    const std::string stored = compress ? Deflate(member.data) : member.data;
    SRPOSE_CHECK(out.size() + stored.size() + member.data.size() < 0xffffffffu,
                 "zip writer: archive over 4 GiB");
    const uint32_t crc = Crc32(member.data);
    const uint32_t offset = static_cast<uint32_t>(out.size());
    const uint16_t method = compress ? 8 : 0;
    PutLittle32(&out, 0x04034b50);
    PutCommonHeader(&out, method, crc, stored.size(), member.data.size(), member.name.size());
    out += member.name;
    out += stored;
    PutLittle32(&central, 0x02014b50);
    PutLittle16(&central, 20);  // version made by
    PutCommonHeader(&central, method, crc, stored.size(), member.data.size(), member.name.size());
    PutLittle16(&central, 0);  // comment
    PutLittle16(&central, 0);  // disk
    PutLittle16(&central, 0);  // internal attributes
    PutLittle32(&central, 0);  // external attributes
    PutLittle32(&central, offset);
    central += member.name;
  }
  const uint16_t count = static_cast<uint16_t>(members.size());
  const uint32_t dir_offset = static_cast<uint32_t>(out.size());
  out += central;
  PutLittle32(&out, 0x06054b50);
  PutLittle16(&out, 0);
  PutLittle16(&out, 0);
  PutLittle16(&out, count);
  PutLittle16(&out, count);
  PutLittle32(&out, static_cast<uint32_t>(central.size()));
  PutLittle32(&out, dir_offset);
  PutLittle16(&out, 0);
  return out;
}

std::vector<ZipMember> ParseZip(const std::string& bytes, const std::string& name,
                                const std::string& format) {
  std::vector<ZipMember> members;
  for (const auto& entry : ReadCentralDirectory(bytes, name, format)) {
    members.push_back({entry.name, MemberBytes(bytes, entry, name), entry.method});
  }
  return members;
}

std::vector<ZipMember> ReadZip(const std::string& path) { return ParseZip(ReadFile(path), path); }

void WriteZip(const std::string& path, const std::vector<ZipMember>& members, bool compress) {
  WriteFileAtomic(path, SerializeZip(members, compress));
}

}  // namespace srpose
