#include "srpose/model/checkpoint.h"

#include <torch/serialize.h>
#include <torch/torch.h>

#include "srpose/core/checkpoint_file.h"
#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/model/flops.h"

namespace srpose {
namespace {

using GenericDict = c10::impl::GenericDict;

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

ModelOptions ReadHyperParameters(const CheckpointDict& hp, const std::string& path) {
  ModelOptions m;
  m.task = hp.Str("task");
  m.n_layers = hp.SmallInt("n_layers");
  m.num_heads = hp.SmallInt("num_heads");
  m.d_model = hp.Has("d_model") ? hp.SmallInt("d_model") : 256;
  m.descriptor_dim = hp.SmallInt("descriptor_dim");
  m.guidance = hp.Bool("guidance", true);
  m.cross_attention = hp.Bool("cross_attention", true);
  m.position_encoding = hp.Bool("position_encoding", true);
  m.intrinsic_calibration = hp.Bool("intrinsic_calibration", true);
  m.token_position = hp.Bool("token_position", false);
  try {
    m.Check();
  } catch (const ConfigError& e) {
    SRPOSE_FAIL(path, ": bad hyper-parameter ", e.what());
  }
  return m;
}

}  // namespace

Checkpoint LoadCheckpoint(const std::string& path) {
  const CheckpointDict top = ReadCheckpointFile(path);
  Checkpoint ck;
  const CheckpointDict hp = top.Sub("hyper_parameters");
  ck.model = ReadHyperParameters(hp, path);
  ck.features = hp.Str("features");
  ck.num_keypoints = hp.Has("num_keypoints") ? hp.Int("num_keypoints") : 1024;
  ck.model_state = top.Sub("model").Tensors();
  ck.extractor_state = top.Has("extractor") ? top.Sub("extractor").Tensors() : TensorMap{};
  ck.extractor_trainable = top.Str("extractor_trainable", "none");
  ck.detector = top.Str("detector", "");
  ck.config = top.Str("config", "");
  if (top.Has("train")) {
    const CheckpointDict train = top.Sub("train");
    ck.train_tensors = train.Sub("tensors").Tensors();
    ck.train_values = train.Sub("values").Ints();
    ck.train_strings = train.Sub("strings").Strings();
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
  top.insert("version", kCheckpointFormatVersion);
  top.insert("hyper_parameters", hp);
  top.insert("model", ToDict(ck.model_state));
  top.insert("extractor", ToDict(ck.extractor_state));
  top.insert("extractor_trainable", ck.extractor_trainable);
  top.insert("detector", ck.detector);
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
