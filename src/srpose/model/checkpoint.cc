#include "srpose/model/checkpoint.h"

#include <torch/serialize.h>
#include <torch/torch.h>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/pickle_check.h"
#include "srpose/model/flops.h"

namespace srpose {
namespace {

using GenericDict = c10::impl::GenericDict;

constexpr int64_t kFormatVersion = 1;

GenericDict StringDict(const c10::TypePtr& value_type) {
  return GenericDict(c10::StringType::get(), value_type);
}

GenericDict ToDict(const TensorMap& map) {
  auto dict = StringDict(c10::TensorType::get());
  for (const auto& [key, tensor] : map)
    dict.insert(key, tensor.detach().to(torch::kCPU).contiguous());
  return dict;
}

std::string ListNames(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size() && i < 6; ++i) out += (i ? ", " : "") + names[i];
  if (names.size() > 6) out += ", ... (" + std::to_string(names.size() - 6) + " more)";
  return out;
}

class DictReader {
 public:
  DictReader(GenericDict dict, std::string what) : dict_(std::move(dict)), what_(std::move(what)) {}
  bool Has(const std::string& key) const { return dict_.contains(key); }
  c10::IValue Get(const std::string& key) const {
    SRPOSE_CHECK(Has(key), what_, ": missing entry '", key, "'");
    return dict_.at(key);
  }
  DictReader Sub(const std::string& key) const {
    const auto value = Get(key);
    SRPOSE_CHECK(value.isGenericDict(), what_, ": entry '", key, "' is not a dict");
    return DictReader(value.toGenericDict(), what_ + ":" + key);
  }
  int64_t Int(const std::string& key) const {
    const auto v = Get(key);
    SRPOSE_CHECK(v.isInt() || v.isBool(), what_, ": '", key, "' must be an integer");
    return v.isBool() ? v.toBool() : v.toInt();
  }
  // An int-sized hyper-parameter: a value that does not fit is refused, not truncated.
  int SmallInt(const std::string& key) const {
    const int64_t v = Int(key);
    SRPOSE_CHECK(v >= 0 && v <= (int64_t{1} << 30), what_, ": '", key, "' = ", v,
                 " is out of range");
    return static_cast<int>(v);
  }
  bool Bool(const std::string& key, bool fallback) const {
    if (!Has(key)) return fallback;
    const auto v = Get(key);
    SRPOSE_CHECK(v.isBool() || v.isInt(), what_, ": '", key, "' must be a bool");
    return v.isBool() ? v.toBool() : v.toInt() != 0;
  }
  std::string Str(const std::string& key) const {
    const auto v = Get(key);
    SRPOSE_CHECK(v.isString(), what_, ": '", key, "' must be a string");
    return v.toStringRef();
  }
  TensorMap Tensors() const {
    TensorMap out;
    for (const auto& item : dict_) {
      SRPOSE_CHECK(item.key().isString() && item.value().isTensor(), what_,
                   ": every entry must be a named tensor");
      out[item.key().toStringRef()] = item.value().toTensor();
    }
    return out;
  }
  template <class F>
  void ForEach(F f) const {
    for (const auto& item : dict_) {
      SRPOSE_CHECK(item.key().isString(), what_, ": keys must be strings");
      f(item.key().toStringRef(), item.value());
    }
  }

 private:
  GenericDict dict_;
  std::string what_;
};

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
  SRPOSE_FAIL(path, ": not a readable srpose checkpoint (", why.substr(0, why.find('\n')), ")");
}

c10::IValue ReadPickle(const std::string& path) {
  const std::string bytes = ReadFile(path);
  SRPOSE_CHECK(!bytes.empty(), path, ": empty file, not a checkpoint");
  try {
    CheckTorchPickle(bytes);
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

Checkpoint LoadCheckpoint(const std::string& path) {
  const c10::IValue root = ReadPickle(path);
  SRPOSE_CHECK(root.isGenericDict(), path, ": not an srpose checkpoint (top level is not a dict)");
  DictReader top(root.toGenericDict(), path);
  if (!top.Has("format") && top.Has("state_dict")) {
    SRPOSE_FAIL(path,
                ": looks like a released Lightning checkpoint; convert it first with: "
                "/usr/bin/python3 scripts/convert_official_checkpoint.py ",
                path, " OUT.ckpt");
  }
  SRPOSE_CHECK(top.Has("format") && top.Str("format") == "srpose", path,
               ": not an srpose checkpoint (no format: srpose entry)");
  SRPOSE_CHECK(top.Int("version") <= kFormatVersion, path, ": checkpoint format version ",
               top.Int("version"), " is newer than this srpose (", kFormatVersion, ")");
  Checkpoint ck;
  const DictReader hp = top.Sub("hyper_parameters");
  ck.model.task = hp.Str("task");
  ck.model.n_layers = hp.SmallInt("n_layers");
  ck.model.num_heads = hp.SmallInt("num_heads");
  ck.model.d_model = hp.Has("d_model") ? hp.SmallInt("d_model") : 256;
  ck.model.descriptor_dim = hp.SmallInt("descriptor_dim");
  ck.model.guidance = hp.Bool("guidance", true);
  ck.model.cross_attention = hp.Bool("cross_attention", true);
  ck.model.position_encoding = hp.Bool("position_encoding", true);
  ck.model.intrinsic_calibration = hp.Bool("intrinsic_calibration", true);
  ck.model.token_position = hp.Bool("token_position", false);
  ck.features = hp.Str("features");
  ck.num_keypoints = hp.Has("num_keypoints") ? hp.Int("num_keypoints") : 1024;
  try {
    ck.model.Check();
  } catch (const ConfigError& e) {
    SRPOSE_FAIL(path, ": bad hyper-parameter ", e.what());
  }
  ck.model_state = top.Sub("model").Tensors();
  ck.extractor_state = top.Has("extractor") ? top.Sub("extractor").Tensors() : TensorMap{};
  ck.extractor_trainable =
      top.Has("extractor_trainable") ? top.Str("extractor_trainable") : std::string("none");
  ck.config = top.Has("config") ? top.Str("config") : "";
  if (top.Has("train")) {
    const DictReader train = top.Sub("train");
    ck.train_tensors = train.Sub("tensors").Tensors();
    train.Sub("values").ForEach([&](const std::string& k, const c10::IValue& v) {
      SRPOSE_CHECK(v.isInt(), path, ": train value '", k, "' is not an integer");
      ck.train_values[k] = v.toInt();
    });
    train.Sub("strings").ForEach([&](const std::string& k, const c10::IValue& v) {
      SRPOSE_CHECK(v.isString(), path, ": train string '", k, "' is not a string");
      ck.train_strings[k] = v.toStringRef();
    });
  }
  return ck;
}

void SaveCheckpoint(const Checkpoint& ck, const std::string& path) {
  auto hp = StringDict(c10::AnyType::get());
  hp.insert("task", ck.model.task);
  hp.insert("n_layers", int64_t{ck.model.n_layers});
  hp.insert("num_heads", int64_t{ck.model.num_heads});
  hp.insert("d_model", int64_t{ck.model.d_model});
  hp.insert("descriptor_dim", int64_t{ck.model.descriptor_dim});
  hp.insert("guidance", ck.model.guidance);
  hp.insert("cross_attention", ck.model.cross_attention);
  hp.insert("position_encoding", ck.model.position_encoding);
  hp.insert("intrinsic_calibration", ck.model.intrinsic_calibration);
  hp.insert("token_position", ck.model.token_position);
  hp.insert("features", ck.features);
  hp.insert("num_keypoints", ck.num_keypoints);

  auto top = StringDict(c10::AnyType::get());
  top.insert("format", std::string("srpose"));
  top.insert("version", kFormatVersion);
  top.insert("hyper_parameters", hp);
  top.insert("model", ToDict(ck.model_state));
  top.insert("extractor", ToDict(ck.extractor_state));
  top.insert("extractor_trainable", ck.extractor_trainable);
  top.insert("config", ck.config);
  if (!ck.train_tensors.empty() || !ck.train_values.empty() || !ck.train_strings.empty()) {
    auto values = StringDict(c10::IntType::get());
    for (const auto& [k, v] : ck.train_values) values.insert(k, v);
    auto strings = StringDict(c10::StringType::get());
    for (const auto& [k, v] : ck.train_strings) strings.insert(k, v);
    auto train = StringDict(c10::AnyType::get());
    train.insert("tensors", ToDict(ck.train_tensors));
    train.insert("values", values);
    train.insert("strings", strings);
    top.insert("train", train);
  }
  const std::vector<char> bytes = torch::pickle_save(top);
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

TensorMap StateDict(const torch::nn::Module& module) {
  TensorMap out;
  for (const auto& item : module.named_parameters(true)) out[item.key()] = item.value();
  for (const auto& item : module.named_buffers(true)) out[item.key()] = item.value();
  return out;
}

void LoadStateDict(torch::nn::Module& module, const TensorMap& state, const std::string& what) {
  const TensorMap own = StateDict(module);
  std::vector<std::string> missing, unexpected, mis_shaped;
  for (const auto& [key, tensor] : own) {
    auto it = state.find(key);
    if (it == state.end()) {
      missing.push_back(key);
    } else if (it->second.sizes() != tensor.sizes()) {
      std::ostringstream s;
      s << key << " (checkpoint " << it->second.sizes() << ", model " << tensor.sizes() << ")";
      mis_shaped.push_back(s.str());
    }
  }
  for (const auto& item : state) {
    if (!own.count(item.first)) unexpected.push_back(item.first);
  }
  SRPOSE_CHECK(missing.empty(), what, ": missing tensors: ", ListNames(missing));
  SRPOSE_CHECK(mis_shaped.empty(), what, ": mis-shaped tensors: ", ListNames(mis_shaped));
  SRPOSE_CHECK(unexpected.empty(), what, ": unexpected tensors: ", ListNames(unexpected));
  torch::NoGradGuard no_grad;
  for (const auto& [key, tensor] : own) {
    const auto& source = state.at(key);
    SRPOSE_CHECK(source.is_floating_point() == tensor.is_floating_point(), what, ": tensor ", key,
                 " has dtype ", source.scalar_type(), ", expected ", tensor.scalar_type());
    tensor.copy_(source);
  }
}

}  // namespace srpose

namespace srpose {
SRPose BuildModel(const Checkpoint& checkpoint, const std::string& what) {
  // Hyper-parameters that describe a far larger model than the weights stored (a damaged
  // or foreign file) are refused before allocating that model.
  int64_t stored = 0;
  for (const auto& item : checkpoint.model_state) stored += item.second.numel();
  const ForwardFlops flops =
      CountForwardFlops(checkpoint.model, checkpoint.model.descriptor_dim, 1, 1, 1);
  const double weights = (flops.projection + flops.linear + flops.heads) / 4;  // 2 tokens x 2
  SRPOSE_CHECK(weights <= 4.0 * static_cast<double>(stored) + 1e6, what, ": hyper-parameters (",
               checkpoint.model.n_layers, " layers, d_model ", checkpoint.model.d_model,
               ") do not match the ", stored, " stored weights");
  SRPose model(checkpoint.model, checkpoint.model.descriptor_dim);
  LoadStateDict(*model, checkpoint.model_state, what);
  return model;
}
}  // namespace srpose
