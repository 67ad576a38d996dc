// srpose infer: the relative pose from given features (--features) of two views.
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>

#include "srpose/cli/app_config.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/features_io.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "srpose/model/checkpoint.h"

namespace srpose::cli {

nlohmann::json PosesJson(const torch::Tensor& rotation, const torch::Tensor& translation) {
  const auto R = rotation.to(torch::kCPU, torch::kFloat64);
  const auto t = translation.to(torch::kCPU, torch::kFloat64);
  nlohmann::json poses = nlohmann::json::array();
  for (int64_t b = 0; b < R.size(0); ++b) {
    nlohmann::json rot = nlohmann::json::array();
    for (int i = 0; i < 3; ++i) {
      rot.push_back({R[b][i][0].item<double>(), R[b][i][1].item<double>(), R[b][i][2].item<double>()});
    }
    poses.push_back({{"rotation", rot},
                     {"translation", {t[b][0].item<double>(), t[b][1].item<double>(), t[b][2].item<double>()}}});
  }
  return poses;
}

int RunInfer(int argc, char** argv) {
  Args args;
  args.Flag("checkpoint", "srpose checkpoint (native or converted)")
      .Flag("features", "npz with keypoints0/1, descriptors0/1, intrinsics0/1 [, bbox0]")
      .Flag("json", "print one JSON object on stdout", true)
      .Flag("threads", "intra-op threads (default: all cores)")
      .Flag("device", "cpu, cuda or cuda:N")
      .Flag("config", "YAML config")
      .Repeated("set", "key=value config overrides");
  args.Parse(argc, argv, 2);
  ResolveConfig(args.Get("config"), args.All("set"), nullptr);
  SetThreads(args.GetInt("threads", 0));
  WarnIfReferenceBlas();
  const torch::Device device = ParseDevice(args.Get("device", "cpu"));
  const std::string checkpoint_path = args.Require("checkpoint");
  const Checkpoint checkpoint = LoadCheckpoint(checkpoint_path);
  SRPose model = BuildModel(checkpoint, checkpoint_path);
  model->eval();
  model->to(device);

  if (!args.Has("features")) {
    throw UsageError("infer needs --features FEATS.npz (image input arrives with the detectors)");
  }
  PoseInput input = ReadFeaturesNpz(args.Get("features"));
  for (auto* t : {&input.keypoints0, &input.keypoints1, &input.descriptors0, &input.descriptors1,
                  &input.intrinsics0, &input.intrinsics1, &input.bbox0}) {
    if (t->defined()) *t = t->to(device);
  }
  torch::NoGradGuard no_grad;
  const auto start = std::chrono::steady_clock::now();
  const PoseOutput out = model->forward(input);
  const double regress_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  SRPOSE_CHECK(torch::isfinite(out.rotation).all().item<bool>() &&
                   torch::isfinite(out.translation).all().item<bool>(),
               "the model produced a non-finite pose");
  nlohmann::json result = {{"poses", PosesJson(out.rotation, out.translation)},
                           {"regress_ms", regress_ms}};
  if (args.Has("json")) {
    std::cout << result.dump() << std::endl;
  } else {
    std::cout << result.dump(2) << std::endl;
  }
  return 0;
}

}  // namespace srpose::cli
