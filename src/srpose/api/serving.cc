#include "srpose/api/serving.h"

#include "srpose/core/error.h"

namespace srpose {

DetectorOptions RecordedDetector(const Checkpoint& checkpoint, const std::string& path) {
  const std::string& text = !checkpoint.detector.empty() ? checkpoint.detector : checkpoint.config;
  if (!text.empty()) {
    try {
      const ConfigSource source = LoadConfigText(text, path + " (recorded detector)");
      if (source.root["detector"]) return ReadConfigSection<DetectorOptions>(source, "detector");
    } catch (const Error& e) {
      SRPOSE_FAIL(path, ": its recorded detector is unreadable: ", e.what());
    }
  }
  DetectorOptions d;
  if (checkpoint.features != kKeypointLevelFeatures) {
    d.name = checkpoint.features;
  } else if (checkpoint.model.descriptor_dim == 128) {
    d.name = "sift";
  }
  return d;
}

DetectorOptions ServingDetector(const Checkpoint& checkpoint, const std::string& path,
                                const ConfigSource& user) {
  return ReadConfigSection(user, "detector", RecordedDetector(checkpoint, path));
}

std::unique_ptr<Detector> MakeServingDetector(const DetectorOptions& options,
                                              const Checkpoint& checkpoint,
                                              const std::string& path) {
  options.Check();
  CheckDetectorServesCheckpoint(options, checkpoint.features, checkpoint.model.descriptor_dim,
                                path);
  if (!options.HasWeights()) return MakeDetector(options, {});
  const TensorMap weights = ChooseSuperPointWeights(
      checkpoint.extractor_state, checkpoint.extractor_trainable != "none", options.weights, path);
  SRPOSE_CHECK(!weights.empty(), path, ": has no ", options.name,
               " (extractor) weights; set detector.weights to a file from scripts/convert_",
               options.name, ".py");
  return MakeDetector(options, weights);
}

SRPose LoadFrozenModel(const Checkpoint& checkpoint, const std::string& path,
                       torch::Device device) {
  SRPose model = BuildModel(checkpoint, path);
  model->eval();
  for (auto& p : model->parameters()) p.set_requires_grad(false);
  model->to(device);
  return model;
}

}  // namespace srpose
