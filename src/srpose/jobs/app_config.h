// The whole resolved config of a run: one section per component. Key names are shared by
// every subcommand and by the Python module (`--set model.n_layers=2`, `set={...}`).
#pragma once

#include <string>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/datasets/options.h"
#include "srpose/eval/options.h"
#include "srpose/features/options.h"
#include "srpose/model/loss.h"
#include "srpose/model/options.h"
#include "srpose/train/options.h"

namespace srpose {

struct AppConfig {
  ModelOptions model;
  DetectorOptions detector;
  DataOptions data;
  TrainerOptions trainer;
  LossOptions loss;
  EvalOptions eval;
  // Checkpoint a training run starts from (fine-tuning); `--init` overrides it.
  std::string init;
  // Folder of the on-disk feature cache shared by training and evaluation.
  std::string cache_dir = "cache/features";

  template <class V>
  void Visit(V& v) {
    v.Section("model", model, "the SRPose regressor");
    v.Section("detector", detector, "the sparse detector (frozen unless detector.trainable)");
    v.Section("data", data, "the pair dataset");
    v.Section("trainer", trainer, "the training loop");
    v.Section("loss", loss, "loss weights");
    v.Section("eval", eval, "the evaluator and its baselines");
    v.Field("init", init, "checkpoint to start training from");
    v.Field("cache_dir", cache_dir, "on-disk feature cache folder");
  }
  void Check() const {
    CheckKey(detector.trainable == "none" || data.HasImages(), "detector.trainable",
             detector.trainable, "needs images to detect on; data.name " + data.name + " has none");
  }
};

// The config of `source` with "key=value" overrides laid over it, validated; the resolved
// YAML goes to *resolved_yaml when given (and to the debug log).
AppConfig ResolveConfig(ConfigSource source, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml);
// The same from a config file (empty: the defaults alone).
AppConfig ResolveConfig(const std::string& config_path, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml);
// The same from a config saved as text (e.g. in a checkpoint), named `name` in messages.
AppConfig ResolveConfigText(const std::string& text, const std::string& name,
                            const std::vector<std::string>& overrides, std::string* resolved_yaml);

}  // namespace srpose
