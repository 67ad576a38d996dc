// srpose detect: keypoints, scores and descriptors of one image into an npz.
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <chrono>
#include <cstdio>

#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/common_flags.h"
#include "srpose/cli/detector_flags.h"
#include "srpose/core/error.h"
#include "srpose/core/npz.h"
#include "srpose/core/runtime.h"
#include "srpose/features/detector.h"
#include "srpose/features/registry.h"
#include "srpose/jobs/jobs.h"

namespace srpose::cli {

// Applies the detector flags shared by detect and infer on top of the config's section.
DetectorOptions DetectorFromFlags(const Args& args, DetectorOptions options) {
  if (args.Has("detector")) options.name = args.Get("detector");
  if (args.Has("max-keypoints")) options.max_keypoints = args.GetInt("max-keypoints", 0);
  if (args.Has("resize")) options.resize = args.Get("resize");
  if (args.Has("device")) options.device = args.Get("device");
  if (args.Has("threshold")) {
    try {
      options.threshold = std::stod(args.Get("threshold"));
    } catch (const std::exception&) {
      throw UsageError("--threshold " + args.Get("threshold") + ": expected a number");
    }
  }
  if (args.Has("aliked-model")) options.aliked_model = args.Get("aliked-model");
  if (!FindDetector(options.name)) {
    throw UsageError("--detector " + options.name + ": expected " + DetectorNameList());
  }
  try {
    options.Check();
  } catch (const ConfigError& e) {
    throw UsageError(std::string("detector ") + e.what());
  }
  return options;
}

void DeclareDetectorFlags(Args* args) {
  args->Flag("detector", DetectorNameList() + " (default: config detector.name)")
      .Flag("aliked-model", "aliked-n16 (default), aliked-t16, aliked-n16rot or aliked-n32")
      .Flag("max-keypoints", "keypoints kept per image")
      .Flag("resize", "WxH to detect on a stretched copy (default 640x480), or none")
      .Flag("threshold", "minimum detection score (default 0)");
}

int RunDetect(int argc, char** argv) {
  Args args;
  args.Flag("checkpoint", "srpose checkpoint or extractor file with the detector's weights")
      .Flag("image", "image file (gray, BGR, BGRA, 8 or 16 bit)")
      .Flag("out", "output npz: keypoints [N,2], scores [N], descriptors [N,D]");
  DeclareCommonFlags(&args);
  DeclareDetectorFlags(&args);
  args.Parse(argc, argv, 2);
  const CommonFlags flags = ReadCommonFlags(args);
  const DetectorOptions options = DetectorFromFlags(args, flags.config.detector);
  const std::string image_path = args.Require("image");
  const std::string out_path = args.Require("out");
  const auto detector = MakeStandaloneDetector(options, args.Get("checkpoint"));
  const cv::Mat image = ReadImage(image_path);
  features::CheckImage(image, image_path);
  const auto start = std::chrono::steady_clock::now();
  const Features f = detector->DetectOne(image);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  WriteNpz(out_path, {{"keypoints", FromTensor(f.keypoints.contiguous())},
                      {"scores", FromTensor(f.scores.contiguous())},
                      {"descriptors", FromTensor(f.descriptors.contiguous())}});
  std::printf("wrote %s: %lld keypoints (%s, %d-d) on %dx%d in %.1f ms\n", out_path.c_str(),
              static_cast<long long>(f.size()), detector->name().c_str(),
              detector->descriptor_dim(), image.cols, image.rows, ms);
  return 0;
}

}  // namespace srpose::cli
