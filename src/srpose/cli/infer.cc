// srpose infer: the relative pose of two views, from given features (--features) or from
// two images and their intrinsics (--image0/--image1/--K0/--K1, through the C++ API).
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "srpose/api/serving.h"
#include "srpose/cli/app_config.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/detector_flags.h"
#include "srpose/cli/features_io.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/runtime.h"
#include "srpose/features/detector.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/pose_input.h"
#include "srpose/srpose.h"
#include "srpose/viz/epipolar.h"

namespace srpose::cli {

nlohmann::json PosesJson(const torch::Tensor& rotation, const torch::Tensor& translation) {
  const auto R = rotation.to(torch::kCPU, torch::kFloat64);
  const auto t = translation.to(torch::kCPU, torch::kFloat64);
  nlohmann::json poses = nlohmann::json::array();
  for (int64_t b = 0; b < R.size(0); ++b) {
    nlohmann::json rot = nlohmann::json::array();
    for (int i = 0; i < 3; ++i) {
      rot.push_back(
          {R[b][i][0].item<double>(), R[b][i][1].item<double>(), R[b][i][2].item<double>()});
    }
    poses.push_back({{"rotation", rot},
                     {"translation",
                      {t[b][0].item<double>(), t[b][1].item<double>(), t[b][2].item<double>()}}});
  }
  return poses;
}

namespace {

// "a,b,c,d" -> four finite-or-not numbers (NaN is refused later, as data); else usage error.
std::array<double, 4> ParseFour(const std::string& flag, const std::string& text) {
  std::array<double, 4> v{};
  std::istringstream in(text);
  std::string item;
  size_t n = 0;
  bool ok = true;
  while (ok && std::getline(in, item, ',')) {
    size_t used = 0;
    try {
      if (n < 4) v[n] = std::stod(item, &used);
    } catch (const std::exception&) {
    }
    ok = n < 4 && used > 0 && used == item.size();
    ++n;
  }
  if (!ok || n != 4) {
    throw UsageError("--" + flag + " " + text + ": expected four comma-separated numbers");
  }
  return v;
}

nlohmann::json PoseResultJson(const PoseResult& r) {
  nlohmann::json rot = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) rot.push_back({r.R_0to1(i, 0), r.R_0to1(i, 1), r.R_0to1(i, 2)});
  const nlohmann::json pose = {{"rotation", rot},
                               {"translation", {r.t_0to1[0], r.t_0to1[1], r.t_0to1[2]}}};
  return {{"poses", nlohmann::json::array({pose})},
          {"valid", r.valid},
          {"num_keypoints0", r.num_keypoints0},
          {"num_keypoints1", r.num_keypoints1},
          {"num_used0", r.num_used0},
          {"detect_ms", r.detect_ms},
          {"regress_ms", r.regress_ms}};
}

void PrintPoseText(const PoseResult& r) {
  for (int i = 0; i < 3; ++i) {
    std::printf("%s [% .6f % .6f % .6f]   %s % .6f\n", i == 0 ? "R_0to1" : "      ", r.R_0to1(i, 0),
                r.R_0to1(i, 1), r.R_0to1(i, 2), i == 0 ? "t_0to1" : "      ", r.t_0to1[i]);
  }
  std::printf("keypoints %d / %d (view 0 used: %d)\ndetect_ms %.1f\nregress_ms %.1f\n",
              r.num_keypoints0, r.num_keypoints1, r.num_used0, r.detect_ms, r.regress_ms);
}

void WriteViz(const std::string& path, const cv::Mat& image0, const cv::Mat& image1,
              const cv::Matx33d& K0, const cv::Matx33d& K1, const std::optional<Box>& box0,
              const PoseResult& r) {
  viz::EpipolarScene scene;
  scene.image0 = image0;
  scene.image1 = image1;
  scene.K0 = K0;
  scene.K1 = K1;
  scene.R_0to1 = r.R_0to1;
  scene.t_0to1 = r.t_0to1;
  scene.keypoints0 = r.keypoints0;
  scene.keypoints1 = r.keypoints1;
  if (box0) {
    scene.box0 = cv::Vec4d(box0->x0, box0->y0, box0->x1, box0->y1);
    scene.used0 = r.used0;
  }
  std::vector<uchar> png;
  SRPOSE_CHECK(cv::imencode(".png", viz::DrawEpipolarLines(scene), png), path,
               ": cannot encode the picture");
  WriteFileAtomic(path, std::string(png.begin(), png.end()));
}

// --image0/--image1: detection and regression through the PoseEstimator, with the detector
// the checkpoint records under what the config, --set and the detector flags say.
int InferImages(const Args& args, const CommonFlags& flags, const Checkpoint& checkpoint) {
  if (!args.Has("image0") || !args.Has("image1")) {
    throw UsageError(
        "infer needs --features FEATS.npz, or --image0 A --image1 B --K0 fx,fy,cx,cy "
        "--K1 fx,fy,cx,cy");
  }
  const std::string path = args.Require("checkpoint");
  DetectorOptions detector = ServingDetector(checkpoint, path, flags.user);
  if (!flags.device.empty()) detector.device = flags.device;
  detector = DetectorFromFlags(args, detector);
  const Precision precision = ApplyPrecisionFlag(args, flags.config.model, &detector);
  const auto k0 = ParseFour("K0", args.Require("K0"));
  const auto k1 = ParseFour("K1", args.Require("K1"));
  const cv::Matx33d K0 = MakeK(k0[0], k0[1], k0[2], k0[3]);
  const cv::Matx33d K1 = MakeK(k1[0], k1[1], k1[2], k1[3]);
  std::optional<Box> box0;
  if (args.Has("bbox")) {
    const auto b = ParseFour("bbox", args.Get("bbox"));
    box0 = Box{b[0], b[1], b[2], b[3]};
  }
  const cv::Mat image0 = ReadImage(args.Require("image0"));
  const cv::Mat image1 = ReadImage(args.Require("image1"));
  features::CheckImage(image0, args.Get("image0"));  // named by file, not "image 0"
  features::CheckImage(image1, args.Get("image1"));
  const PoseEstimator estimator(checkpoint, path, detector, precision);
  const PoseResult r = estimator.Estimate(image0, K0, image1, K1, box0);
  SRPOSE_CHECK(r.valid, "no pose for ", args.Get("image0"), " and ", args.Get("image1"), ": ",
               r.reason);
  if (args.Has("viz")) WriteViz(args.Get("viz"), image0, image1, K0, K1, box0, r);
  if (args.Has("json")) {
    std::cout << PoseResultJson(r).dump() << std::endl;
  } else {
    PrintPoseText(r);
  }
  return 0;
}

// --features: the regressor alone on given features (one or more pairs).
int InferFeatures(const Args& args, const CommonFlags& flags, const Checkpoint& checkpoint) {
  const torch::Device device = ParseDevice(flags.device.empty() ? "cpu" : flags.device);
  SRPose model = LoadFrozenModel(checkpoint, args.Require("checkpoint"), device);
  DetectorOptions unused;  // features are given: only the regressor's precision applies
  const Precision precision = ApplyPrecisionFlag(args, flags.config.model, &unused);
  CheckPrecision(precision, device, args.Has("precision") ? "--precision" : "model.precision");
  const std::vector<RegressorPair> pairs = ReadFeaturesNpz(args.Get("features"));  // names it
  torch::NoGradGuard no_grad;
  const auto start = std::chrono::steady_clock::now();
  // The input builder and the model check shapes, K and keypoint counts; their messages get
  // the file name.
  const PoseOutput out = [&] {
    try {
      return ForwardAt(*model, MakePoseInput(pairs, device), precision);
    } catch (const Error& e) {
      SRPOSE_FAIL(args.Get("features"), ": ", e.what());
    }
  }();
  const double regress_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  SRPOSE_CHECK(torch::isfinite(out.rotation).all().item<bool>() &&
                   torch::isfinite(out.translation).all().item<bool>(),
               "the model produced a non-finite pose");
  nlohmann::json result = {{"poses", PosesJson(out.rotation, out.translation)},
                           {"regress_ms", regress_ms}};
  std::cout << (args.Has("json") ? result.dump() : result.dump(2)) << std::endl;
  return 0;
}

}  // namespace

int RunInfer(int argc, char** argv) {
  Args args;
  args.Flag("checkpoint", "srpose checkpoint (native or converted)")
      .Flag("features",
            "npz with keypoints0/1, descriptors0/1, intrinsics0/1 [, bbox0, image_size0/1]")
      .Flag("image0", "first image (instead of --features)")
      .Flag("image1", "second image")
      .Flag("K0", "intrinsics of image 0: fx,fy,cx,cy (pixels of the original image)")
      .Flag("K1", "intrinsics of image 1: fx,fy,cx,cy")
      .Flag("bbox", "object task: box in image 0, x0,y0,x1,y1 pixels (inclusive)")
      .Flag("viz", "write a PNG with the epipolar lines of the predicted pose")
      .Flag("json", "print one JSON object on stdout", true);
  DeclareCommonFlags(&args);
  DeclareDetectorFlags(&args);
  DeclarePrecisionFlag(&args);
  args.Parse(argc, argv, 2);
  const CommonFlags flags = ReadCommonFlags(args);
  if (args.Has("features") && (args.Has("image0") || args.Has("image1"))) {
    throw UsageError("infer takes either --features or --image0/--image1, not both");
  }
  const std::string path = args.Require("checkpoint");
  const Checkpoint checkpoint = LoadCheckpoint(path);
  return args.Has("features") ? InferFeatures(args, flags, checkpoint)
                              : InferImages(args, flags, checkpoint);
}

}  // namespace srpose::cli
