#include "srpose/core/checkpoint_file.h"

#include <torch/serialize.h>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/pickle_check.h"

namespace srpose {
namespace {

[[noreturn]] void Refuse(const std::string& path, const std::string& bytes,
                         const std::string& why) {
  // The pickle is stored uncompressed, so the Lightning markers are visible in the bytes.
  if (bytes.find("pytorch-lightning_version") != std::string::npos ||
      bytes.find("lightning.fabric") != std::string::npos) {
    SRPOSE_FAIL(path,
                ": this is a released Lightning checkpoint; convert it first with: "
                "/usr/bin/python3 scripts/convert_official_checkpoint.py ",
                path, " OUT.ckpt");
  }
  SRPOSE_FAIL(path, ": not a readable srpose checkpoint (", why.substr(0, why.find('\n')),
              "); convert released SRPose checkpoints with scripts/convert_official_checkpoint.py "
              "and superpoint_v1.pth with scripts/convert_superpoint.py");
}

c10::IValue ReadPickle(const std::string& path) {
  const std::string bytes = ReadFile(path);
  SRPOSE_CHECK(!bytes.empty(), path, ": empty file, not a checkpoint");
  try {
    CheckTorchPickle(bytes);  // before LibTorch trusts its globals and length fields
  } catch (const PickleRefused& e) {
    if (!IsLightningGlobal(e.name())) SRPOSE_FAIL(path, ": ", e.what());
    Refuse(path, bytes, e.what());
  } catch (const Error& e) {
    Refuse(path, bytes, e.what());
  }
  try {
    return torch::pickle_load(std::vector<char>(bytes.begin(), bytes.end()));
  } catch (const c10::Error& e) {
    Refuse(path, bytes, e.what_without_backtrace());
  }
}

}  // namespace

c10::IValue CheckpointDict::Get(const std::string& key) const {
  SRPOSE_CHECK(Has(key), what_, ": missing entry '", key, "'");
  return dict_.at(key);
}

CheckpointDict CheckpointDict::Sub(const std::string& key) const {
  const auto value = Get(key);
  SRPOSE_CHECK(value.isGenericDict(), what_, ": entry '", key, "' is not a dict");
  return CheckpointDict(value.toGenericDict(), what_ + ":" + key);
}

int64_t CheckpointDict::Int(const std::string& key) const {
  const auto v = Get(key);
  SRPOSE_CHECK(v.isInt() || v.isBool(), what_, ": '", key, "' must be an integer");
  return v.isBool() ? v.toBool() : v.toInt();
}

int CheckpointDict::SmallInt(const std::string& key) const {
  const int64_t v = Int(key);
  SRPOSE_CHECK(v >= 0 && v <= (int64_t{1} << 30), what_, ": '", key, "' = ", v, " is out of range");
  return static_cast<int>(v);
}

bool CheckpointDict::Bool(const std::string& key, bool fallback) const {
  if (!Has(key)) return fallback;
  const auto v = Get(key);
  SRPOSE_CHECK(v.isBool() || v.isInt(), what_, ": '", key, "' must be a bool");
  return v.isBool() ? v.toBool() : v.toInt() != 0;
}

std::string CheckpointDict::Str(const std::string& key) const {
  const auto v = Get(key);
  SRPOSE_CHECK(v.isString(), what_, ": '", key, "' must be a string");
  return v.toStringRef();
}

std::string CheckpointDict::Str(const std::string& key, const std::string& fallback) const {
  return Has(key) ? Str(key) : fallback;
}

TensorMap CheckpointDict::Tensors() const {
  TensorMap out;
  for (const auto& item : dict_) {
    SRPOSE_CHECK(item.key().isString() && item.value().isTensor(), what_,
                 ": every entry must be a named tensor");
    out[item.key().toStringRef()] = item.value().toTensor();
  }
  return out;
}

std::map<std::string, int64_t> CheckpointDict::Ints() const {
  std::map<std::string, int64_t> out;
  for (const auto& item : dict_) {
    SRPOSE_CHECK(item.key().isString() && item.value().isInt(), what_,
                 ": every entry must be a named integer");
    out[item.key().toStringRef()] = item.value().toInt();
  }
  return out;
}

std::map<std::string, std::string> CheckpointDict::Strings() const {
  std::map<std::string, std::string> out;
  for (const auto& item : dict_) {
    SRPOSE_CHECK(item.key().isString() && item.value().isString(), what_,
                 ": every entry must be a named string");
    out[item.key().toStringRef()] = item.value().toStringRef();
  }
  return out;
}

CheckpointDict ReadCheckpointFile(const std::string& path) {
  const c10::IValue root = ReadPickle(path);
  SRPOSE_CHECK(root.isGenericDict(), path, ": not an srpose checkpoint (top level is not a dict)");
  CheckpointDict top(root.toGenericDict(), path);
  if (!top.Has("format") && top.Has("state_dict")) {
    SRPOSE_FAIL(path,
                ": looks like a released Lightning checkpoint; convert it first with: "
                "/usr/bin/python3 scripts/convert_official_checkpoint.py ",
                path, " OUT.ckpt");
  }
  SRPOSE_CHECK(top.Has("format") && top.Get("format").isString() && top.Str("format") == "srpose",
               path, ": not an srpose checkpoint (no format: srpose entry)");
  SRPOSE_CHECK(top.Int("version") <= kCheckpointFormatVersion, path, ": checkpoint format version ",
               top.Int("version"), " is newer than this srpose (", kCheckpointFormatVersion, ")");
  return top;
}

}  // namespace srpose
