#include "srpose/core/npz.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <numeric>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/little_endian.h"
#include "srpose/core/zip.h"

namespace srpose {
namespace {

struct TypeInfo {
  NpyType type;
  char kind;
  int size;
  const char* name;
};

constexpr TypeInfo kTypes[] = {
    {NpyType::kBool, 'b', 1, "bool"},       {NpyType::kInt8, 'i', 1, "int8"},
    {NpyType::kInt16, 'i', 2, "int16"},     {NpyType::kInt32, 'i', 4, "int32"},
    {NpyType::kInt64, 'i', 8, "int64"},     {NpyType::kUInt8, 'u', 1, "uint8"},
    {NpyType::kUInt16, 'u', 2, "uint16"},   {NpyType::kUInt32, 'u', 4, "uint32"},
    {NpyType::kUInt64, 'u', 8, "uint64"},   {NpyType::kFloat32, 'f', 4, "float32"},
    {NpyType::kFloat64, 'f', 8, "float64"},
};

const TypeInfo& Info(NpyType type) {
  for (const auto& info : kTypes) {
    if (info.type == type) return info;
  }
  SRPOSE_FAIL("unknown npy type");
}

// Value text of `key` in the npy header dict, e.g. "'<f4'" or "(1, 300, 2)".
std::string HeaderValue(const std::string& header, const std::string& key,
                        const std::string& name) {
  const std::string quoted = "'" + key + "'";
  const auto at = header.find(quoted);
  SRPOSE_CHECK(at != std::string::npos, name, ": npy header has no ", quoted, " entry");
  auto pos = header.find(':', at + quoted.size());
  SRPOSE_CHECK(pos != std::string::npos, name, ": malformed npy header");
  ++pos;
  while (pos < header.size() && header[pos] == ' ') ++pos;
  SRPOSE_CHECK(pos < header.size(), name, ": malformed npy header");
  size_t end = pos;
  if (header[pos] == '(' || header[pos] == '[') {
    end = header.find(header[pos] == '(' ? ')' : ']', pos);
    SRPOSE_CHECK(end != std::string::npos, name, ": malformed npy header");
    return header.substr(pos, end - pos + 1);
  }
  if (header[pos] == '\'' || header[pos] == '"') {
    end = header.find(header[pos], pos + 1);
    SRPOSE_CHECK(end != std::string::npos, name, ": malformed npy header");
    return header.substr(pos, end - pos + 1);
  }
  while (end < header.size() && header[end] != ',' && header[end] != '}') ++end;
  return header.substr(pos, end - pos);
}

std::vector<int64_t> ParseShape(const std::string& text, const std::string& name) {
  SRPOSE_CHECK(text.size() >= 2 && text.front() == '(' && text.back() == ')', name,
               ": npy shape must be a tuple, got ", text);
  std::vector<int64_t> shape;
  std::string item;
  const std::string inner = text.substr(1, text.size() - 2) + ",";
  for (const char c : inner) {
    if (c == ' ') continue;
    if (c != ',') {
      item += c;
      continue;
    }
    if (item.empty()) continue;
    SRPOSE_CHECK(std::all_of(item.begin(), item.end(), ::isdigit) && item.size() < 18, name,
                 ": bad npy shape entry '", item, "'");
    shape.push_back(std::stoll(item));
    item.clear();
  }
  return shape;
}

void ByteSwap(std::vector<uint8_t>* data, int item) {
  for (size_t i = 0; i + item <= data->size(); i += item) {
    std::reverse(data->begin() + i, data->begin() + i + item);
  }
}

// Reorders Fortran-order bytes (first index fastest) into C order.
std::vector<uint8_t> FortranToC(const std::vector<uint8_t>& in, const std::vector<int64_t>& shape,
                                int item) {
  const size_t rank = shape.size();
  const int64_t n = in.size() / item;
  std::vector<uint8_t> out(in.size());
  std::vector<int64_t> index(rank, 0);
  for (int64_t f = 0; f < n; ++f) {
    // index holds the multi-index of Fortran position f.
    int64_t c = 0;
    for (size_t d = 0; d < rank; ++d) c = c * shape[d] + index[d];
    std::memcpy(out.data() + c * item, in.data() + f * item, item);
    for (size_t d = 0; d < rank; ++d) {
      if (++index[d] < shape[d]) break;
      index[d] = 0;
    }
  }
  return out;
}

}  // namespace

int64_t NpyArray::numel() const {
  if (std::find(shape.begin(), shape.end(), 0) != shape.end()) return 0;  // no overflow
  return std::accumulate(shape.begin(), shape.end(), int64_t{1}, std::multiplies<int64_t>());
}

std::string NpyArray::ShapeString() const {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

int ItemSize(NpyType type) { return Info(type).size; }
const char* TypeName(NpyType type) { return Info(type).name; }

NpyArray ParseNpy(const std::string& b, const std::string& name) {
  SRPOSE_CHECK(b.size() >= 10 && b.compare(0, 6, "\x93NUMPY") == 0, name,
               ": not an npy array (bad magic)");
  const int major = static_cast<uint8_t>(b[6]);
  SRPOSE_CHECK(major >= 1 && major <= 3, name, ": unsupported npy version ", major);
  const size_t header_len = major == 1 ? LittleU16(b, 8) : (b.size() >= 12 ? LittleU32(b, 8) : 0);
  const size_t header_at = major == 1 ? 10 : 12;
  SRPOSE_CHECK(header_at + header_len <= b.size(), name, ": truncated npy header");
  const std::string header = b.substr(header_at, header_len);

  std::string descr = HeaderValue(header, "descr", name);
  SRPOSE_CHECK(descr.size() >= 4 && (descr.front() == '\'' || descr.front() == '"'), name,
               ": structured npy dtypes are not supported (descr ", descr, ")");
  descr = descr.substr(1, descr.size() - 2);
  const char order = descr[0];
  const char kind = descr[1];
  SRPOSE_CHECK(order == '<' || order == '>' || order == '|' || order == '=', name, ": bad dtype '",
               descr, "'");
  SRPOSE_CHECK(descr.size() > 2 && descr.size() <= 4 &&
                   std::all_of(descr.begin() + 2, descr.end(), ::isdigit),
               name, ": unsupported dtype '", descr, "'");
  const int size = std::stoi(descr.substr(2));
  NpyArray array;
  bool found = false;
  for (const auto& info : kTypes) {
    if (info.kind == kind && info.size == size) array.type = info.type, found = true;
  }
  SRPOSE_CHECK(found, name, ": unsupported dtype '", descr,
               "' (supported: bool, int8-64, uint8-64, float32, float64)");

  const std::string fortran = HeaderValue(header, "fortran_order", name);
  SRPOSE_CHECK(fortran == "True" || fortran == "False", name, ": bad fortran_order ", fortran);
  array.shape = ParseShape(HeaderValue(header, "shape", name), name);
  const size_t data_at = header_at + header_len;
  // Element count checked against the bytes present before multiplying on, so a hostile
  // shape can neither overflow nor ask for a huge allocation.
  const bool empty = std::find(array.shape.begin(), array.shape.end(), 0) != array.shape.end();
  // The extents other than zeros multiply to at most the bytes present (or 2^40 for an empty
  // array), so no element count below can overflow.
  const uint64_t limit = empty ? uint64_t{1} << 40 : (b.size() - data_at) / size;
  uint64_t count = 1;
  for (int64_t d : array.shape) {
    SRPOSE_CHECK(d >= 0 && d < (int64_t{1} << 40), name, ": bad shape ", array.ShapeString());
    if (d == 0) continue;
    count *= static_cast<uint64_t>(d);
    SRPOSE_CHECK(count <= limit, name, ": truncated npy data (shape ", array.ShapeString(), " ",
                 TypeName(array.type), " needs more than the ", b.size() - data_at,
                 " bytes present)");
  }
  if (empty) count = 0;
  const uint64_t bytes = count * size;
  SRPOSE_CHECK(b.size() - data_at >= bytes, name, ": truncated npy data (expected ", bytes,
               " bytes for ", array.ShapeString(), " ", TypeName(array.type), ", found ",
               b.size() - data_at, ")");
  array.data.assign(b.begin() + data_at, b.begin() + data_at + bytes);
  if (order == '>' && size > 1) ByteSwap(&array.data, size);
  if (fortran == "True" && array.shape.size() > 1) {
    array.data = FortranToC(array.data, array.shape, size);
  }
  return array;
}

std::string SerializeNpy(const NpyArray& array) {
  const TypeInfo& info = Info(array.type);
  std::string shape = "(";
  for (size_t i = 0; i < array.shape.size(); ++i) {
    shape += std::to_string(array.shape[i]) + (array.shape.size() == 1 ? "," : "");
    if (i + 1 < array.shape.size()) shape += ", ";
  }
  shape += ")";
  std::string descr =
      std::string(info.size == 1 ? "|" : "<") + info.kind + std::to_string(info.size);
  std::string header =
      "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  const size_t total = 10 + header.size() + 1;
  header += std::string((64 - total % 64) % 64, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out.push_back(1);
  out.push_back(0);
  PutLittle16(&out, static_cast<uint16_t>(header.size()));
  out += header;
  out.append(reinterpret_cast<const char*>(array.data.data()), array.data.size());
  return out;
}

NpzArrays ParseNpz(const std::string& b, const std::string& name) {
  NpzArrays arrays;
  for (const auto& member : ParseZip(b, name, "an npz")) {
    std::string key = member.name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    arrays[key] = ParseNpy(member.data, name + ":" + key);
  }
  return arrays;
}

std::string SerializeNpz(const NpzArrays& arrays, bool compress) {
  std::vector<ZipMember> members;
  for (const auto& [key, array] : arrays) members.push_back({key + ".npy", SerializeNpy(array)});
  return SerializeZip(members, compress);
}

NpyArray ReadNpy(const std::string& path) { return ParseNpy(ReadFile(path), path); }
NpzArrays ReadNpz(const std::string& path) { return ParseNpz(ReadFile(path), path); }

void WriteNpz(const std::string& path, const NpzArrays& arrays, bool compress) {
  WriteFileAtomic(path, SerializeNpz(arrays, compress));
}

torch::Tensor ToTensor(const NpyArray& array, const std::string& name) {
  torch::ScalarType st = torch::kFloat32;
  switch (array.type) {
    case NpyType::kBool:
      st = torch::kBool;
      break;
    case NpyType::kInt8:
      st = torch::kInt8;
      break;
    case NpyType::kInt16:
      st = torch::kInt16;
      break;
    case NpyType::kInt32:
      st = torch::kInt32;
      break;
    case NpyType::kInt64:
      st = torch::kInt64;
      break;
    case NpyType::kUInt8:
      st = torch::kUInt8;
      break;
    case NpyType::kFloat32:
      st = torch::kFloat32;
      break;
    case NpyType::kFloat64:
      st = torch::kFloat64;
      break;
    case NpyType::kUInt16: {
      std::vector<int32_t> v(array.numel());
      for (size_t i = 0; i < v.size(); ++i) {
        uint16_t x;
        std::memcpy(&x, array.data.data() + 2 * i, 2);
        v[i] = x;
      }
      return torch::tensor(v, torch::kInt32).reshape(array.shape);
    }
    case NpyType::kUInt32:
    case NpyType::kUInt64: {
      const int item = ItemSize(array.type);
      std::vector<int64_t> v(array.numel());
      for (size_t i = 0; i < v.size(); ++i) {
        uint64_t x = 0;
        std::memcpy(&x, array.data.data() + item * i, item);
        SRPOSE_CHECK(x <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max()), name,
                     ": uint64 value ", x, " does not fit int64");
        v[i] = static_cast<int64_t>(x);
      }
      return torch::tensor(v, torch::kInt64).reshape(array.shape);
    }
  }
  auto tensor = torch::empty(array.shape, torch::TensorOptions().dtype(st));
  if (!array.data.empty()) std::memcpy(tensor.data_ptr(), array.data.data(), array.data.size());
  return tensor;
}

NpyArray FromTensor(const torch::Tensor& input) {
  const torch::Tensor t = input.detach().to(torch::kCPU).contiguous();
  NpyArray array;
  switch (t.scalar_type()) {
    case torch::kBool:
      array.type = NpyType::kBool;
      break;
    case torch::kInt8:
      array.type = NpyType::kInt8;
      break;
    case torch::kInt16:
      array.type = NpyType::kInt16;
      break;
    case torch::kInt32:
      array.type = NpyType::kInt32;
      break;
    case torch::kInt64:
      array.type = NpyType::kInt64;
      break;
    case torch::kUInt8:
      array.type = NpyType::kUInt8;
      break;
    case torch::kFloat32:
      array.type = NpyType::kFloat32;
      break;
    case torch::kFloat64:
      array.type = NpyType::kFloat64;
      break;
    default:
      SRPOSE_FAIL("npy writer: unsupported tensor dtype ", t.scalar_type());
  }
  array.shape.assign(t.sizes().begin(), t.sizes().end());
  const auto* begin = static_cast<const uint8_t*>(t.data_ptr());
  array.data.assign(begin, begin + t.numel() * t.element_size());
  return array;
}

const NpyArray& Member(const NpzArrays& arrays, const std::string& key, const std::string& file) {
  auto it = arrays.find(key);
  if (it != arrays.end()) return it->second;
  std::string keys;
  for (const auto& item : arrays) keys += (keys.empty() ? "" : ", ") + item.first;
  SRPOSE_FAIL(file, ": missing array '", key, "' (present: ", keys.empty() ? "none" : keys, ")");
}

}  // namespace srpose
