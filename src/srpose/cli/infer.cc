// srpose infer: the relative pose of two views, from given features (--features), from
// two images and their intrinsics (--image0/--image1/--K0/--K1), or for every pair of a
// JSON-lines file (--pairs), the last two through the C++ API.
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "srpose/api/pair_lines.h"
#include "srpose/api/pose_picture.h"
#include "srpose/api/public_types.h"
#include "srpose/api/serving.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/common_flags.h"
#include "srpose/cli/detector_flags.h"
#include "srpose/cli/features_io.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/progress.h"
#include "srpose/core/runtime.h"
#include "srpose/features/detector.h"
#include "srpose/jobs/jobs.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/pose_input.h"
#include "srpose/model/regressor.h"
#include "srpose/srpose.h"

namespace srpose::cli {

namespace {

nlohmann::json PosesJson(const std::vector<geometry::Pose>& T_0to1) {
  nlohmann::json poses = nlohmann::json::array();
  for (const geometry::Pose& T : T_0to1) poses.push_back(PoseJson(T));
  return poses;
}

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
  return {{"poses", PosesJson({PoseOf(r)})},    {"valid", r.valid},
          {"num_keypoints0", r.num_keypoints0}, {"num_keypoints1", r.num_keypoints1},
          {"num_used0", r.num_used0},           {"detect_ms", r.detect_ms},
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
  std::vector<uchar> png;
  SRPOSE_CHECK(cv::imencode(".png", DrawPosePicture(image0, image1, K0, K1, box0, r), png), path,
               ": cannot encode the picture");
  WriteFileAtomic(path, std::string(png.begin(), png.end()));
}

// The PoseEstimator of --image0/--image1 and --pairs: the detector the checkpoint records
// under what the config, --set and the detector flags say, at the precision asked.
PoseEstimator ServingEstimator(const Args& args, const CommonFlags& flags,
                               const Checkpoint& checkpoint) {
  ServingRequest request;
  request.user = flags.user;
  request.device = flags.device;
  request.precision = PrecisionFlag(args);
  request.precision_what = "--precision";
  request.model = flags.config.model;
  request.adjust = [&args](DetectorOptions d) { return DetectorFromFlags(args, d); };
  return ServeCheckpoint(checkpoint, args.Require("checkpoint"), request);
}

// --image0/--image1: one pair through the PoseEstimator.
int InferImages(const Args& args, const CommonFlags& flags, const Checkpoint& checkpoint) {
  if (!args.Has("image0") || !args.Has("image1")) {
    throw UsageError(
        "infer needs --features FEATS.npz, --pairs PAIRS.jsonl, or --image0 A --image1 B "
        "--K0 fx,fy,cx,cy --K1 fx,fy,cx,cy");
  }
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
  const PoseEstimator estimator = ServingEstimator(args, flags, checkpoint);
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
  // The input builder and the model check shapes, K and keypoint counts; their messages get
  // the file name.
  const Regression regression = [&] {
    try {
      return Regressor(model, precision).Run(pairs);
    } catch (const Error& e) {
      SRPOSE_FAIL(args.Get("features"), ": ", e.what());
    }
  }();
  std::vector<geometry::Pose> poses;
  for (const RegressedPose& p : regression.poses) {
    SRPOSE_CHECK(geometry::IsFinite(p.T_0to1), "the model produced a non-finite pose");
    poses.push_back(p.T_0to1);
  }
  nlohmann::json result = {{"poses", PosesJson(poses)}, {"regress_ms", regression.regress_ms}};
  std::cout << (args.Has("json") ? result.dump() : result.dump(2)) << std::endl;
  return 0;
}

// --pairs: every line's pair through PoseEstimator::EstimateBatch; one pose line per input
// line, written atomically at the end. A bad line (--bad-lines refuse, the default) stops
// the run before or when it is reached, naming FILE:LINE; with skip it is reported the same
// way on stderr and as a refused output line.
int InferPairs(const Args& args, const CommonFlags& flags, const Checkpoint& checkpoint) {
  const std::string file = args.Get("pairs");
  const std::string out_path = args.Require("out");
  const std::string bad = args.Get("bad-lines", "refuse");
  if (bad != "refuse" && bad != "skip") {
    throw UsageError("--bad-lines " + bad + ": expected refuse or skip");
  }
  BatchOptions options;
  options.skip_bad = bad == "skip";
  options.lookahead = args.GetInt("lookahead", 1);
  if (options.lookahead < 0) throw UsageError("--lookahead must be >= 0");
  // Lines refused at parsing are in `skipped`, merged into the output in line order.
  const auto [lines, skipped] = ReadPairLines(file, args.Get("root"), options.skip_bad);
  const std::filesystem::path out_dir = std::filesystem::path(out_path).parent_path();
  EnsureWritableDir(out_dir.empty() ? "." : out_dir.string());
  const PoseEstimator estimator = ServingEstimator(args, flags, checkpoint);
  std::vector<PairRequest> requests;
  for (const auto& p : lines) requests.push_back(p.request);
  ProgressBar bar("infer", static_cast<int64_t>(requests.size()), "pairs",
                  !args.Has("no-progress"));
  size_t valid = 0, refused = 0;
  std::vector<nlohmann::ordered_json> rows;
  const auto start = std::chrono::steady_clock::now();
  estimator.EstimateBatch(requests, options, [&](size_t i, const PoseResult& r) {
    valid += r.valid, refused += r.refused;
    if (r.refused) spdlog::warn("{} (skipped)", r.reason);
    rows.push_back(PoseLineJson(lines[i], r));
    bar.Update(1, internal::Concat(valid, " valid"));
  });
  bar.Finish();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  rows.insert(rows.end(), skipped.begin(), skipped.end());
  std::stable_sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) {
    return a["line"].template get<size_t>() < b["line"].template get<size_t>();
  });
  std::string body;
  for (const auto& row : rows) body += row.dump() + "\n";
  WriteFileAtomic(out_path, body);
  spdlog::info("wrote {} poses to {}: {} valid, {} refused; {:.1f} s, {:.2f} pairs/s", rows.size(),
               out_path, valid, refused + skipped.size(), seconds,
               static_cast<double>(requests.size()) / std::max(seconds, 1e-9));
  return 0;
}

}  // namespace

int RunInfer(int argc, char** argv) {
  Args args;
  args.Flag("checkpoint", "srpose checkpoint (native or converted)")
      .Flag("features",
            "npz with keypoints0/1, descriptors0/1, intrinsics0/1 [, bbox0, image_size0/1]")
      .Flag("pairs",
            "JSON lines, one pair each (as `srpose data --out` writes): image0, "
            "image1, K0, K1 [, bbox0, id]")
      .Flag("out", "with --pairs: JSON lines, one pose per input line (written atomically)")
      .Flag("root",
            "with --pairs: folder that relative image paths are under (default: as "
            "written, from the working folder)")
      .Flag("bad-lines", "with --pairs: refuse (default: stop at the first bad line) or skip")
      .Flag("lookahead", "with --pairs: pairs detected ahead of the regressor (default 1)")
      .Flag("no-progress", "no progress bar", true)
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
  const int inputs =
      args.Has("features") + args.Has("pairs") + (args.Has("image0") || args.Has("image1"));
  if (inputs > 1) {
    throw UsageError("infer takes one of --features, --pairs or --image0/--image1");
  }
  if (!args.Has("pairs")) {
    for (const char* flag : {"out", "root", "bad-lines", "lookahead"}) {
      if (args.Has(flag)) throw UsageError(std::string("--") + flag + " needs --pairs");
    }
  }
  const std::string path = args.Require("checkpoint");
  const Checkpoint checkpoint = LoadCheckpoint(path);
  if (args.Has("pairs")) return InferPairs(args, flags, checkpoint);
  return args.Has("features") ? InferFeatures(args, flags, checkpoint)
                              : InferImages(args, flags, checkpoint);
}

}  // namespace srpose::cli
