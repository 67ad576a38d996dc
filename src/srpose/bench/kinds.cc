#include "srpose/bench/kinds.h"

#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>

#include "srpose/core/build_info.h"
#include "srpose/core/cpu_profile.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/flag_parse.h"
#include "srpose/core/npz.h"
#include "srpose/core/precision.h"
#include "srpose/core/registry.h"
#include "srpose/core/runtime.h"
#include "srpose/datasets/pair.h"
#include "srpose/datasets/registry.h"
#include "srpose/eval/baselines.h"
#include "srpose/features/cache.h"
#include "srpose/features/detector.h"
#include "srpose/features/registry.h"
#include "srpose/features/trainable_superpoint.h"
#include "srpose/geometry/camera.h"
#include "srpose/metrics/statistics.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/pose_input.h"
#include "srpose/srpose.h"
#include "srpose/train/feature_source.h"
#include "srpose/train/trainer.h"

namespace srpose::bench {
namespace {

// A textured 640 x 480 8-bit image (blurred noise) and a view of it through a small
// homography, so that detectors find keypoints and matching finds inliers.
std::pair<cv::Mat, cv::Mat> SyntheticPair(uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(480, 640, CV_8UC1), image0, image1;
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, image0, cv::Size(0, 0), 2.0);
  cv::normalize(image0, image0, 0, 255, cv::NORM_MINMAX);
  const cv::Matx33d H(0.98, 0.03, 8.0, -0.02, 0.99, 5.0, 2e-5, -1e-5, 1.0);
  cv::warpPerspective(image0, image1, H, image0.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return {image0, image1};
}

// The detector's weights from --checkpoint, else its registered random ones (timing only).
TensorMap DetectorWeights(const DetectorOptions& detector, const std::string& checkpoint) {
  if (!checkpoint.empty()) return LoadExtractorWeights(checkpoint);
  const DetectorSpec& spec = DetectorNamed(detector.name);
  return spec.random_weights ? spec.random_weights(detector) : TensorMap{};
}

// FLOPs of one detection on a 640 x 480 image (0 where the registry counts none: SIFT, ORB).
double DetectorFlops(const DetectorOptions& detector, int64_t keypoints) {
  const DetectorSpec& spec = DetectorNamed(detector.name);
  return spec.flops ? spec.flops(detector, 640, 480, keypoints) : 0;
}

// The detector's variant (aliked: its model) and, where it has a choice of them, the
// convolutions that ran, into the JSON.
void AddVariant(const DetectorOptions& detector, nlohmann::json* j) {
  const DetectorSpec& spec = DetectorNamed(detector.name);
  if (spec.variant) (*j)["model"] = spec.variant(detector);
  if (spec.gemm_convolutions) (*j)["cpu_conv"] = detector.CpuConvKernels();
}

// The sift-ransac baseline's path on a pair: mutual nearest neighbours with the ratio test,
// essential matrix by RANSAC and the pose (eval/baselines.h).
void RansacPair(const Detector& sift, const cv::Mat& image0, const cv::Mat& image1) {
  const auto f = sift.Detect({image0, image1});
  const auto matches = eval::MutualNearestNeighbours(f[0].descriptors, f[1].descriptors, 0.8);
  SRPOSE_CHECK(matches.size() >= 5, "bench ransac: only ", matches.size(),
               " matches on the synthetic pair");
  std::vector<Eigen::Vector2d> p0, p1;
  const auto k0 = f[0].keypoints.accessor<float, 2>(), k1 = f[1].keypoints.accessor<float, 2>();
  for (const auto& [i, j] : matches) {
    p0.emplace_back(k0[i][0], k0[i][1]);
    p1.emplace_back(k1[j][0], k1[j][1]);
  }
  const Eigen::Matrix3d K = geometry::MakeK(500, 500, 320, 240);
  eval::EstimateEssentialPose(p0, p1, K, K, eval::EssentialOptions());
}

BenchResult RunRegressor(BenchContext& c) {
  const int dim = c.model.descriptor_dim > 0 ? c.model.descriptor_dim : 256;
  BenchResult r = BenchRegressor(c.model, dim, c.batch, c.keypoints, c.timing);
  (*c.json)["batch"] = c.batch;
  (*c.json)["pairs_per_s"] = r.items_per_s;
  return r;
}

BenchResult RunTrainStepKind(BenchContext& c) {
  const int dim = c.model.descriptor_dim > 0 ? c.model.descriptor_dim : 256;
  const bool recompute = c.trainer.recompute_layers;
  const AttentionPath attention = ParseAttentionPath(c.trainer.attention);
  BenchResult r =
      BenchTrainStep(c.model, dim, c.batch, c.keypoints, c.timing, 0, recompute, attention);
  (*c.json)["recompute_layers"] = recompute;
  (*c.json)["attention"] = c.trainer.attention;
  for (const auto& [part, ms] : r.phases_ms) (*c.json)["phases_ms"][part] = ms;
  (*c.json)["batch"] = c.batch;
  (*c.json)["pairs_per_s"] = r.items_per_s;
  return r;
}

BenchResult RunSgemm(BenchContext& c) {
  const int64_t size = c.values.GetInt("size", 2048);
  if (size < 1) throw UsageError("--size must be >= 1");
  (*c.json)["size"] = size;
  return BenchSgemm(size, c.timing);
}

// --shape MxKxN in the run's precision (fp32, or bf16 where the CPU has it).
BenchResult RunGemm(BenchContext& c) {
  const std::string shape = c.values.Get("shape", "2048x2048x2048");
  long long m = 0, k = 0, n = 0;
  char x1 = 0, x2 = 0, extra = 0;
  if (std::sscanf(shape.c_str(), "%lld%c%lld%c%lld%c", &m, &x1, &k, &x2, &n, &extra) != 5 ||
      x1 != 'x' || x2 != 'x' || m < 1 || k < 1 || n < 1 || m * k > (1LL << 28) ||
      k * n > (1LL << 28) || m * n > (1LL << 28)) {
    throw UsageError("--shape must be MxKxN with each matrix at most 2^28 elements (got '" + shape +
                     "')");
  }
  const bool bf16 = c.timing.precision == Precision::kBf16;
  (*c.json)["m"] = m, (*c.json)["k"] = k, (*c.json)["n"] = n;
  const ScopedMatmulPrecision tf32(c.timing.precision, c.timing.device);  // TF32 on CUDA
  return BenchGemm(m, k, n, bf16 ? torch::kBFloat16 : torch::kFloat32, c.timing);
}

DetectorOptions BenchDetectorOptions(const BenchContext& c, const std::string& name) {
  DetectorOptions detector = c.detector;
  detector.name = name;
  detector.max_keypoints = static_cast<int>(c.keypoints);
  detector.device = c.timing.device.str();
  if (c.precision_given) detector.precision = PrecisionName(c.timing.precision);
  try {
    detector.Check();
  } catch (const ConfigError& e) {
    throw UsageError("detector." + std::string(e.what()));
  }
  return detector;
}

std::unique_ptr<Detector> BenchDetector(const BenchContext& c, const std::string& name) {
  const DetectorOptions detector = BenchDetectorOptions(c, name);
  (*c.json)["image"] = "640x480";
  (*c.json)["precision"] = detector.precision;
  AddVariant(detector, c.json);
  return MakeDetector(detector, DetectorWeights(detector, c.values.Get("checkpoint")));
}

BenchResult TimeFn(const std::function<void()>& fn, const TimingOptions& timing) {
  BenchResult r;
  r.timing = TimeRuns(fn, timing);
  r.items_per_s = 1e3 / r.timing.median_ms;
  return r;
}

// --batch images (default 1) through one Detect call: one network batch per size.
BenchResult RunDetector(BenchContext& c, const std::string& name) {
  const auto detector = BenchDetector(c, name);
  const std::vector<cv::Mat> images(c.batch, SyntheticPair(0).first);
  BenchResult r = TimeFn([&] { detector->Detect(images); }, c.timing);
  r.flops = DetectorFlops(BenchDetectorOptions(c, name), c.keypoints) * c.batch;
  r.gflops = r.flops / (r.timing.median_ms * 1e6);
  r.items_per_s = c.batch * 1e3 / r.timing.median_ms;
  (*c.json)["batch"] = c.batch;
  (*c.json)["images_per_s"] = r.items_per_s;
  return r;
}

// An in-memory checkpoint for the detector `name`: a seeded random model of the bench's
// options and the detector's (random or --checkpoint) weights, served by the C++ API.
PoseEstimator BenchEstimator(const BenchContext& c, const std::string& name) {
  const DetectorOptions detector = BenchDetectorOptions(c, name);
  Checkpoint ck;
  ck.features = name;
  ck.model = c.model;
  ck.model.descriptor_dim = detector.DescriptorDim();
  ck.extractor_state = DetectorWeights(detector, c.values.Get("checkpoint"));
  torch::manual_seed(0);
  ck.model_state = StateDict(*SRPose(ck.model, ck.model.descriptor_dim));
  if (c.values.Has("save-checkpoint")) SaveCheckpoint(ck, c.values.Get("save-checkpoint"));
  (*c.json)["detector"] = name;
  (*c.json)["image"] = "640x480 jpg";
  (*c.json)["precision"] = detector.precision;
  (*c.json)["layers"] = ck.model.n_layers;
  (*c.json)["regressor_precision"] = PrecisionName(c.timing.precision);
  AddVariant(detector, c.json);
  return PoseEstimator(ck, "bench", detector, c.timing.precision);
}

// `count` + 1 synthetic JPEG files of `size` (the textured image, each frame a small
// homography of the previous one) at the paths path_of(i), quality 95.
void WriteBenchFrames(int count, const cv::Size& size,
                      const std::function<std::string(int)>& path_of) {
  cv::Mat image;
  cv::resize(SyntheticPair(0).first, image, size, 0, 0, cv::INTER_LINEAR);  // 640x480: a copy
  for (int i = 0; i <= count; ++i) {
    const std::string path = path_of(i);
    SRPOSE_CHECK(cv::imwrite(path, image, {cv::IMWRITE_JPEG_QUALITY, 95}), path, ": cannot write");
    const cv::Matx33d H(0.99, 0.02, 6.0, -0.015, 0.995, 4.0, 1e-5, -1e-5, 1.0);
    cv::warpPerspective(image, image, H, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  }
}

// `count` + 1 of them at 640 x 480 in a fresh temporary folder; returns their paths.
std::vector<std::string> WriteBenchImages(int count, const std::string& dir) {
  std::filesystem::create_directories(dir);
  std::vector<std::string> paths;
  WriteBenchFrames(count, cv::Size(640, 480), [&](int i) {
    paths.push_back(dir + "/" + std::to_string(i) + ".jpg");
    return paths.back();
  });
  return paths;
}

std::string BenchTempDir(const std::string& what) {
  return (std::filesystem::temp_directory_path() /
          ("srpose_bench_" + what + "_" + std::to_string(::getpid())))
      .string();
}

// Two JPEG files to a pose through PoseEstimator::EstimateBatch (the path of `infer` and
// eval): the median of each stage over the timed runs, and what the stages leave out.
BenchResult RunPair(BenchContext& c) {
  const std::string name = c.values.Get("detector", "superpoint");
  const PoseEstimator estimator = BenchEstimator(c, name);
  const std::string dir = BenchTempDir("pair");
  const auto paths = WriteBenchImages(1, dir);
  PairRequest request;
  request.image0 = paths[0], request.image1 = paths[1];
  request.K0 = request.K1 = MakeK(500, 500, 320, 240);
  BatchOptions inline_options;
  inline_options.lookahead = 0;
  std::vector<PoseResult> runs;
  BenchResult r = TimeFn(
      [&] {
        runs.push_back(estimator.EstimateBatch({request}, inline_options).front());
        SRPOSE_CHECK(runs.back().valid, "bench pair: ", runs.back().reason);
      },
      c.timing);
  std::filesystem::remove_all(dir);
  runs.erase(runs.begin(), runs.end() - c.timing.runs);  // the warm-up runs
  std::vector<double> decode, detect, regress, other;
  for (size_t i = 0; i < runs.size(); ++i) {
    decode.push_back(runs[i].decode_ms);
    detect.push_back(runs[i].detect_ms);
    regress.push_back(runs[i].regress_ms);
    other.push_back(r.timing.ms[i] - decode[i] - detect[i] - regress[i]);
  }
  // Medians as median_ms takes them (numpy's: the mean of the two middle runs).
  (*c.json)["decode_ms"] = metrics::NumpyMedian(decode);
  (*c.json)["detect_ms"] = metrics::NumpyMedian(detect);
  (*c.json)["regress_ms"] = metrics::NumpyMedian(regress);
  (*c.json)["other_ms"] = metrics::NumpyMedian(other);  // input checks, model input, copies
  (*c.json)["found"] = {runs.front().num_keypoints0, runs.front().num_keypoints1};
  return r;
}

// A sequence of --pairs pairs (image i with i + 1) through one EstimateBatch call with
// --lookahead (default 1): pairs per second with detection overlapping regression.
BenchResult RunPairs(BenchContext& c) {
  const int count = c.values.GetInt("pairs", 8);
  const int lookahead = c.values.GetInt("lookahead", 1);
  if (count < 1 || lookahead < 0) throw UsageError("--pairs must be >= 1, --lookahead >= 0");
  const PoseEstimator estimator = BenchEstimator(c, c.values.Get("detector", "superpoint"));
  const std::string dir = BenchTempDir("pairs");
  const auto paths = WriteBenchImages(count, dir);
  std::vector<PairRequest> requests(count);
  for (int i = 0; i < count; ++i) {
    requests[i].image0 = paths[i], requests[i].image1 = paths[i + 1];
    requests[i].K0 = requests[i].K1 = MakeK(500, 500, 320, 240);
  }
  BatchOptions options;
  options.lookahead = lookahead;
  BenchResult r = TimeFn([&] { estimator.EstimateBatch(requests, options); }, c.timing);
  std::filesystem::remove_all(dir);
  r.items_per_s = count * 1e3 / r.timing.median_ms;
  (*c.json)["pairs"] = count;
  (*c.json)["lookahead"] = lookahead;
  (*c.json)["pairs_per_s"] = r.items_per_s;
  return r;
}

BenchResult RunRansac(BenchContext& c) {
  const auto detector = BenchDetector(c, "sift");
  const auto images = SyntheticPair(0);
  return TimeFn([&] { RansacPair(*detector, images.first, images.second); }, c.timing);
}

// The built-in renderer: one pair of data.synthetic (task, sizes) per run, new pairs each
// time, on the calling thread.
BenchResult RunRender(BenchContext& c) {
  DataOptions data = c.data;
  data.name = "synthetic";
  const auto dataset = MakeDataset(data, "train");
  size_t next = 0;
  BenchResult r = TimeFn([&] { dataset->Get(next++ % dataset->Size()); }, c.timing);
  (*c.json)["task"] = data.synthetic.task;
  (*c.json)["pairs_per_s"] = r.items_per_s;
  return r;
}

// The feature cache: a hit (read back from disk) against the miss that computed it.
BenchResult RunCache(BenchContext& c) {
  const auto detector = BenchDetector(c, c.detector.name);
  const std::string dir = BenchTempDir("cache");
  std::filesystem::create_directories(dir);
  const std::string image = dir + "/image.png";
  SRPOSE_CHECK(cv::imwrite(image, SyntheticPair(0).first), image, ": cannot write");
  FeatureCache cache(dir + "/cache", *detector);
  cache.GetOrCompute(image);  // the miss
  BenchResult r = TimeFn([&] { cache.GetOrCompute(image); }, c.timing);
  (*c.json)["miss_ms"] = cache.stats().compute_ms;
  (*c.json)["detector"] = detector->name();
  std::filesystem::remove_all(dir);
  return r;
}

// A map-free training scene under `dir`: frames + 1 textured JPEG files of `size` (each a
// small homography of the previous one), pairs (i, i + 1) in overlaps.npz; the data
// options that read it (K native, augmentation as `data` has it).
DataOptions WriteLoaderScene(const std::string& dir, const cv::Size& size, int pairs,
                             DataOptions data) {
  const std::string scene = dir + "/train/s00000";
  std::filesystem::create_directories(scene + "/seq0");
  std::string poses, intrinsics;
  torch::Tensor idxs = torch::zeros({pairs, 4}, torch::kInt64);
  WriteBenchFrames(pairs, size, [&](int i) {
    char name[32];
    std::snprintf(name, sizeof(name), "seq0/frame_%05d.jpg", i);
    poses += std::string(name) + " 1 0 0 0 " + std::to_string(0.1 * i) + " 0 0\n";
    intrinsics += std::string(name) + " 500 500 " + std::to_string(size.width / 2) + " " +
                  std::to_string(size.height / 2) + " " + std::to_string(size.width) + " " +
                  std::to_string(size.height) + "\n";
    if (i < pairs) idxs[i][1] = i, idxs[i][3] = i + 1;
    return scene + "/" + name;
  });
  WriteFileAtomic(scene + "/poses.txt", poses);
  WriteFileAtomic(scene + "/intrinsics.txt", intrinsics);
  WriteNpz(scene + "/overlaps.npz",
           {{"idxs", FromTensor(idxs)}, {"overlaps", FromTensor(torch::full({pairs}, 0.5))}});
  data.name = "mapfree";
  data.root = dir;
  data.mapfree.width = size.width;
  data.mapfree.height = size.height;
  return data;
}

// The loading half of an end-to-end training batch (EndToEndFeatureSource::Prepare: read,
// decode, augment, resize to detector.resize, gray, stack per size; pinned on CUDA) on
// --workers threads, from the config's dataset when it has image files, else from a
// generated map-free training scene of --image-size JPEGs (default 1296x968, ScanNet's
// stored size) with the config's augmentation. Each run is the next --batch pairs.
BenchResult RunLoader(BenchContext& c) {
  const int workers = c.values.GetInt("workers", LoaderThreads(c.trainer.workers));
  if (workers < 1) throw UsageError("--workers must be >= 1");
  DataOptions data = c.data;
  const bool generated = DatasetNamed(data.name).generated;
  const std::string dir = BenchTempDir("loader");
  if (generated) {
    const std::string size = c.values.Get("image-size", "1296x968");
    int w = 0, h = 0;
    if (!ParseWxH(size, &w, &h) || w < 16 || h < 16 || w > 8192 || h > 8192) {
      throw UsageError("--image-size must be WxH with 16 <= W, H <= 8192 (got '" + size + "')");
    }
    data = WriteLoaderScene(dir, cv::Size(w, h), 8, data);
    (*c.json)["image"] = size + " jpg";
  } else if (c.values.Has("image-size")) {
    throw UsageError("--image-size is for the generated scene (data.name synthetic)");
  }
  DetectorOptions detector = BenchDetectorOptions(c, "superpoint");
  detector.trainable = "none";
  const TrainableSuperPoint superpoint(detector, DetectorWeights(detector, ""));
  const auto source = MakeEndToEndSource(data, "train", superpoint);
  source->StartEpoch(static_cast<uint64_t>(c.trainer.seed), 0);
  WorkerPool pool(workers);
  const bool pin = c.timing.device.is_cuda();
  size_t next = 0;
  BenchResult r = TimeFn(
      [&] {
        std::vector<size_t> indices;
        for (int64_t k = 0; k < c.batch; ++k) indices.push_back(next++ % source->Size());
        source->Prepare(indices, &pool, pin);
      },
      c.timing);
  std::filesystem::remove_all(dir);
  r.items_per_s = c.batch * 1e3 / r.timing.median_ms;
  (*c.json)["data"] = generated ? "generated mapfree scene" : data.name;
  (*c.json)["augment"] = data.augment;
  (*c.json)["resize"] = detector.resize;
  (*c.json)["batch"] = c.batch;
  (*c.json)["workers"] = workers;
  (*c.json)["pin_memory"] = pin;
  (*c.json)["pairs_per_s"] = r.items_per_s;
  (*c.json)["pairs_per_s_per_worker"] = r.items_per_s / workers;
  // OpenCV runs its own threads inside a worker: CPU time says how many cores feed a GPU.
  (*c.json)["pairs_per_cpu_s"] = c.batch * 1e3 / r.timing.cpu_median_ms;
  return r;
}

void AddTiming(const BenchResult& r, const TimingOptions& timing, nlohmann::json* j) {
  (*j)["device"] = timing.device.str();
  if (!j->contains("precision")) (*j)["precision"] = PrecisionName(timing.precision);
  (*j)["threads"] = Threads();
  (*j)["blas"] = BlasLibrary();
  (*j)["malloc"] = MallocLibrary();
  (*j)["runs"] = timing.runs;
  (*j)["median_ms"] = r.timing.median_ms;
  (*j)["min_ms"] = r.timing.min_ms;
  (*j)["max_ms"] = r.timing.max_ms;
  (*j)["runs_ms"] = r.timing.ms;
  (*j)["cpu_median_ms"] = r.timing.cpu_median_ms;
  (*j)["gflop"] = r.flops / 1e9;
  (*j)["gflops"] = r.gflops;
  (*j)["peak_rss_mb"] = r.timing.peak_rss_mb;
  (*j)["peak_delta_mb"] = r.timing.peak_delta_mb;
  (*j)["peak_reset"] = r.timing.peak_reset;
  if (timing.device.is_cuda()) (*j)["gpu_peak_mb"] = r.timing.gpu_peak_mb;
}

// The CPU the numbers were taken on and the instruction sets each library ran with
// (SRPOSE_CPU_PROFILE caps them: core/cpu_profile.h).
nlohmann::json CpuJson() {
  const CpuReport r = ReadCpuReport();
  std::vector<std::string> opencv;
  for (const int id : {CV_CPU_AVX2, CV_CPU_AVX_512F, CV_CPU_AVX512_SKX}) {
    if (cv::checkHardwareSupport(id)) opencv.push_back(cv::getHardwareFeatureName(id));
  }
  nlohmann::json caps = nlohmann::json::object();  // what scripts give the released code too
  for (const auto& [name, value] : CpuProfileEnvironment(ActiveCpuProfile())) caps[name] = value;
  return {{"model", r.model},
          {"vendor", r.vendor},
          {"family", r.family},
          {"model_number", r.model_number},
          {"stepping", r.stepping},
          {"isa", r.isa},
          {"profile", r.profile},
          {"caps", caps},
          {"native_bf16", r.native_bf16},
          {"aten", r.aten},
          {"onednn", r.onednn},
          {"openblas", r.openblas},
          {"opencv", opencv}};
}

// Built on first use, after every detector is registered (DetectorNameList reads the table).
std::vector<BenchKind> MakeKinds() {
  // name, run, its flags, the detector it times alone, fp32 only, sized by --keypoints
  const KindFlag checkpoint{"checkpoint", "detector weights from this checkpoint (default random)"};
  const KindFlag detector{"detector",
                          "the detector: " + DetectorNameList() + " (default superpoint)"};
  const KindFlag save_checkpoint{
      "save-checkpoint", "also write the served random checkpoint here (scripts/bench_python.py)"};
  const KindFlag size{"size", "the matrices are size x size (default 2048)"};
  const KindFlag shape{"shape", "MxKxN, C [M, N] = A [M, K] B [K, N] (default 2048x2048x2048)"};
  const KindFlag pairs{"pairs", "how many pairs in the batch (default 8)"};
  const KindFlag lookahead{"lookahead", "pairs detected ahead of the regressor (default 1)"};
  const KindFlag workers{"workers", "loading threads (default trainer.workers, 0: the cores)"};
  const KindFlag image_size{"image-size", "WxH of the generated JPEG scene (default 1296x968)"};
  std::vector<BenchKind> kinds = {{"regressor", RunRegressor, {}, "", false, true},
                                  {"sgemm", RunSgemm, {size}, "", true, false},
                                  {"gemm", RunGemm, {shape}, "", false, false},
                                  {"train-step", RunTrainStepKind, {}, "", false, true}};
  for (const std::string& name : DetectorNames()) {
    kinds.push_back({name,
                     [name](BenchContext& c) { return RunDetector(c, name); },
                     {checkpoint},
                     name,
                     false,
                     true});
  }
  kinds.insert(kinds.end(),
               {{"pair", RunPair, {checkpoint, detector, save_checkpoint}, "", false, true},
                {"pairs",
                 RunPairs,
                 {checkpoint, detector, save_checkpoint, pairs, lookahead},
                 "",
                 false,
                 true},
                {"ransac", RunRansac, {}, "", false, true},
                {"render", RunRender, {}, "", false, false},
                {"cache", RunCache, {checkpoint}, "", false, false},
                {"loader", RunLoader, {workers, image_size}, "", false, false}});
  return kinds;
}

const BenchKind& KindNamed(const std::string& what) {
  for (const BenchKind& k : Kinds()) {
    if (k.name == what) return k;
  }
  throw UsageError("--what " + what + ": expected one of " + KindNames());
}

// A kind flag given to a kind that does not read it names the kinds that do.
void CheckKindFlags(const BenchKind& kind, const std::map<std::string, std::string>& given) {
  for (const auto& entry : given) {
    const std::string& name = entry.first;
    const std::vector<std::string> readers = KindsReading(name);
    if (std::find(readers.begin(), readers.end(), kind.name) != readers.end()) continue;
    SRPOSE_CHECK(!readers.empty(), "bench: --", name, " is not a kind's flag");
    throw UsageError("--" + name + " is for --what " + NameList(readers));
  }
}

TimingOptions ResolveTiming(const BenchRequest& q, bool train) {
  TimingOptions timing;
  timing.device = ParseDevice(q.device);
  timing.runs = q.runs.value_or(train ? 3 : 5);  // a train step takes ~a minute
  timing.warmup = q.warmup.value_or(1);
  if (timing.runs < 1) throw UsageError("--runs must be >= 1");
  if (timing.warmup < 0) throw UsageError("--warmup must be >= 0");
  timing.precision =
      ParsePrecision(q.precision.value_or(train ? q.trainer.precision : "fp32"), "--precision");
  return timing;
}

// The context of `kind` from the request: the shared values resolved to the kind's
// defaults (a training step: 1024 keypoints, batch 32; the loader: trainer.batch_size).
BenchContext ResolveContext(const BenchKind& kind, const BenchRequest& q, nlohmann::json* j) {
  const bool train = kind.name == "train-step";
  if (q.precision && kind.fp32_only) throw UsageError("--precision: " + kind.name + " is fp32");
  BenchContext c;
  c.model = q.model, c.detector = q.detector, c.data = q.data, c.trainer = q.trainer;
  c.timing = ResolveTiming(q, train);
  c.precision_given = q.precision.has_value();
  if (q.layers) c.model.n_layers = *q.layers;
  c.model.Check();
  c.keypoints = q.keypoints.value_or(train ? 1024 : 2048);
  c.batch = q.batch.value_or(train ? 32 : kind.name == "loader" ? q.trainer.batch_size : 1);
  if (c.keypoints < 1 || c.batch < 1) throw UsageError("--keypoints and --batch must be >= 1");
  c.values = KindValues(q.kind_flags);
  c.json = j;
  return c;
}

}  // namespace

std::string KindValues::Get(const std::string& name, const std::string& fallback) const {
  const auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

int KindValues::GetInt(const std::string& name, int fallback) const {
  return Has(name) ? ParseFlagInt(name, Get(name)) : fallback;
}

const std::vector<BenchKind>& Kinds() {
  static const std::vector<BenchKind> kinds = MakeKinds();  // the detector table is sealed
  return kinds;
}

std::string KindNames() {
  std::vector<std::string> names;
  for (const BenchKind& k : Kinds()) names.push_back(k.name);
  return NameList(names, ", ");
}

std::vector<std::string> KindsReading(const std::string& flag) {
  std::vector<std::string> names;
  for (const BenchKind& k : Kinds()) {
    const auto same = [&](const KindFlag& f) { return f.name == flag; };
    if (std::any_of(k.flags.begin(), k.flags.end(), same)) names.push_back(k.name);
  }
  return names;
}

std::vector<KindFlag> KindFlags() {
  std::vector<KindFlag> flags;
  for (const BenchKind& k : Kinds()) {
    for (const KindFlag& f : k.flags) {
      const auto same = [&](const KindFlag& g) { return g.name == f.name; };
      if (std::none_of(flags.begin(), flags.end(), same)) flags.push_back(f);
    }
  }
  return flags;
}

nlohmann::json RunBench(const BenchRequest& request) {
  const BenchKind& kind = KindNamed(request.what);
  CheckKindFlags(kind, request.kind_flags);
  nlohmann::json j = {{"what", kind.name}};
  BenchContext c = ResolveContext(kind, request, &j);
  if (kind.sized) j["keypoints"] = c.keypoints;
  if (kind.name == "regressor" || kind.name == "train-step") j["layers"] = c.model.n_layers;
  // What no CPU runs (bf16 SIFT) is refused before what this CPU does not run.
  if (!kind.detector.empty()) BenchDetectorOptions(c, kind.detector);
  CheckPrecision(c.timing.precision, c.timing.device, "--precision");
  AddTiming(kind.run(c), c.timing, &j);
  const BuildInfo build = ReadBuildInfo();
  j["libtorch_version"] = build.libtorch_version;
  j["cuda_compiled"] = build.cuda_compiled;
  j["cpu"] = CpuJson();
  return j;
}

}  // namespace srpose::bench
