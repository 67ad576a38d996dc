// PoseEstimator: checkpoint + detector loaded once; detection, input checks and the SRPose
// forward pass per call (see srpose/srpose.h for the contract). Estimate and eval's SRPose
// go through EstimateBatch: images read and detected once each (ahead of the regressor on
// a loader thread), then one forward per pair.
#include <torch/cuda.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <iomanip>
#include <mutex>
#include <sstream>
#include <thread>
#include <unordered_map>

#include "srpose/api/public_types.h"
#include "srpose/api/serving.h"
#include "srpose/core/device_streams.h"
#include "srpose/core/runtime.h"
#include "srpose/features/detector.h"
#include "srpose/geometry/camera.h"
#include "srpose/model/checkpoint.h"
#include "srpose/model/pose_input.h"
#include "srpose/model/regressor.h"
#include "srpose/srpose.h"

namespace srpose {
namespace {

using Clock = std::chrono::steady_clock;

// Wall time since `start`, after the GPU work this thread queued (its current stream only:
// the lookahead thread's detection does not wait for the regressor's kernels).
double MsSince(Clock::time_point start, const torch::Device& device) {
  SynchronizeCurrentStream(device);
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

void CheckBox(const Box& b, const cv::Size& image_size) {
  SRPOSE_CHECK(
      std::isfinite(b.x0) && std::isfinite(b.y0) && std::isfinite(b.x1) && std::isfinite(b.y1),
      "box0 contains NaN or infinite values");
  SRPOSE_CHECK(b.x0 < b.x1 && b.y0 < b.y1, "box0 (", b.x0, ", ", b.y0, ", ", b.x1, ", ", b.y1,
               ") is inverted or empty: need x0 < x1 and y0 < y1");
  if (image_size.area() == 0) return;
  SRPOSE_CHECK(
      b.x1 >= 0 && b.y1 >= 0 && b.x0 <= image_size.width - 1 && b.y0 <= image_size.height - 1,
      "box0 (", b.x0, ", ", b.y0, ", ", b.x1, ", ", b.y1, ") lies outside image 0 (",
      image_size.width, "x", image_size.height, ")");
}

RegressorView View(const Features& f, const cv::Matx33d& K) {
  return {f.keypoints, f.descriptors, {ToEigen(K), f.width, f.height}};
}

Features ToFeatures(const ViewFeatures& view, int descriptor_dim, const char* name) {
  const int64_t n = static_cast<int64_t>(view.keypoints.size());
  const cv::Mat& d = view.descriptors;
  SRPOSE_CHECK(n == 0 || (d.type() == CV_32FC1 && d.rows == n && d.cols == descriptor_dim), name,
               ": descriptors must be ", n, " x ", descriptor_dim, " CV_32F, got ", d.rows, " x ",
               d.cols, " (type ", d.type(), ")");
  Features f;
  f.keypoints = torch::empty({n, 2});
  if (n) std::copy_n(&view.keypoints[0].x, 2 * n, f.keypoints.data_ptr<float>());
  f.descriptors = n ? torch::from_blob(d.clone().data, {n, descriptor_dim}, torch::kFloat32).clone()
                    : torch::zeros({0, descriptor_dim});
  f.scores = torch::zeros({n});
  SRPOSE_CHECK(torch::isfinite(f.keypoints).all().item<bool>() &&
                   torch::isfinite(f.descriptors).all().item<bool>(),
               name, ": keypoints or descriptors contain NaN or infinite values");
  f.width = view.image_size.width;
  f.height = view.image_size.height;
  return f;
}

std::string Prefixed(const std::string& name, const std::string& message) {
  return name.empty() ? message : name + ": " + message;
}

// One distinct image of a batch: where it comes from and, once loaded, its features or
// the error that stopped them. The loader writes a slot once; the regressor reads it after
// the loader's hand-over and clears it after its last pair.
struct ImageSlot {
  std::string path;  // the file to read, or "" for given (maybe empty) pixels
  cv::Mat pixels;
  std::string label;  // names the image in messages
  size_t last_pair = 0;
  Features features;
  double decode_ms = 0, detect_ms = 0;
  std::exception_ptr error;
};

struct BatchPlan {
  std::vector<ImageSlot> images;
  std::vector<std::array<size_t, 2>> pair_images;  // slots of each pair's two views
  std::vector<std::vector<size_t>> new_images;     // the slots each pair is first to need
};

// Distinct images in order of first use: a file path, or the key of given pixels; given
// pixels without a key are never shared.
BatchPlan PlanBatch(const std::vector<PairRequest>& pairs) {
  BatchPlan plan;
  std::unordered_map<std::string, size_t> by_key;
  for (size_t i = 0; i < pairs.size(); ++i) {
    const PairRequest& p = pairs[i];
    std::array<size_t, 2> slots{};
    plan.new_images.emplace_back();
    for (int v = 0; v < 2; ++v) {
      const std::string& key = v == 0 ? p.image0 : p.image1;
      const cv::Mat& pixels = v == 0 ? p.pixels0 : p.pixels1;
      const auto found = key.empty() ? by_key.end() : by_key.find(key);
      if (found != by_key.end()) {
        slots[v] = found->second;
      } else {
        ImageSlot slot;
        slot.path = pixels.empty() ? key : "";  // no pixels and no path: CheckImage says so
        slot.pixels = pixels;
        slot.label = key.empty() ? internal::Concat("image ", v) : key;
        slots[v] = plan.images.size();
        plan.new_images.back().push_back(slots[v]);
        if (!key.empty()) by_key.emplace(key, slots[v]);
        plan.images.push_back(std::move(slot));
      }
      plan.images[slots[v]].last_pair = i;
    }
    plan.pair_images.push_back(slots);
  }
  return plan;
}

void LoadSlot(const Detector& detector, const torch::Device& device, ImageSlot* slot) {
  try {
    auto start = Clock::now();
    const cv::Mat image = slot->path.empty() ? slot->pixels : ReadImage(slot->path);
    slot->decode_ms = MsSince(start, torch::kCPU);
    features::CheckImage(image, slot->label);
    torch::NoGradGuard no_grad;  // thread-local: the loader thread needs its own
    start = Clock::now();
    slot->features = detector.DetectOne(image);
    slot->detect_ms = MsSince(start, device);
  } catch (...) {
    slot->error = std::current_exception();
  }
}

// Loads the images of pair p before the regressor asks for them: on one thread that stays
// at most `lookahead` pairs ahead (freed images keep the memory bounded), or, with
// lookahead 0, in the caller when it asks.
class ImageLoader {
 public:
  ImageLoader(BatchPlan* plan, const Detector& detector, torch::Device device, int lookahead)
      : plan_(plan), detector_(detector), device_(device), lookahead_(lookahead) {
    if (lookahead_ > 0) thread_ = std::thread([this] { Run(); });
  }
  ~ImageLoader() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  ImageLoader(const ImageLoader&) = delete;
  ImageLoader& operator=(const ImageLoader&) = delete;

  // Blocks until pair p's images are loaded (or have failed).
  void WaitFor(size_t p) {
    if (lookahead_ == 0) return LoadPair(p);
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return loaded_ > p; });
    }
    // Detected on the loader's stream (finished: it synchronised it), read on this one.
    for (size_t s : plan_->pair_images[p]) {
      const Features& f = plan_->images[s].features;
      UsedOnCurrentStream({f.keypoints, f.scores, f.descriptors});
    }
  }
  // Pair p is regressed: its images used for the last time are freed, the loader moves on.
  void Done(size_t p) {
    for (size_t s : plan_->pair_images[p]) {
      if (plan_->images[s].last_pair == p) plan_->images[s].features = Features{};
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_ = p + 1;
    }
    changed_.notify_all();
  }

 private:
  void LoadPair(size_t p) {
    for (size_t s : plan_->new_images[p]) LoadSlot(detector_, device_, &plan_->images[s]);
  }
  void Run() {
    at::init_num_threads();            // this thread's OpenMP team: the size the caller set
    const SideStream stream(device_);  // detection overlaps the caller's regression
    for (size_t p = 0; p < plan_->pair_images.size(); ++p) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        changed_.wait(lock, [&] { return stop_ || p <= done_ + lookahead_; });
        if (stop_) return;
      }
      LoadPair(p);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        loaded_ = p + 1;
      }
      changed_.notify_all();
    }
  }

  BatchPlan* plan_;
  const Detector& detector_;
  torch::Device device_;
  size_t lookahead_;
  std::mutex mutex_;
  std::condition_variable changed_;
  size_t loaded_ = 0, done_ = 0;  // pairs loaded / regressed
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace

cv::Matx33d MakeK(double fx, double fy, double cx, double cy) {
  return cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
}

struct PoseEstimator::Impl {
  DetectorOptions detector_options;
  bool object_task = false;
  int descriptor_dim = 0;
  torch::Device device = torch::kCPU;
  std::unique_ptr<Regressor> regressor;
  std::unique_ptr<Detector> detector;

  PoseResult Regress(const Features& f0, const Features& f1, const cv::Matx33d& K0,
                     const cv::Matx33d& K1, const std::optional<Box>& box0,
                     bool attention = false) const;
  PoseResult RunPair(const PairRequest& request, const BatchPlan& plan, size_t index,
                     const BatchOptions& options) const;
  void CheckCall(const cv::Matx33d& K0, const cv::Matx33d& K1, const std::optional<Box>& box0,
                 const cv::Size& size0) const {
    geometry::CheckIntrinsics(ToEigen(K0), "K0");
    geometry::CheckIntrinsics(ToEigen(K1), "K1");
    SRPOSE_CHECK(!object_task || box0, "this is an object-task checkpoint: it needs box0");
    SRPOSE_CHECK(object_task || !box0,
                 "box0 given to a scene-task checkpoint (only object checkpoints take a box)");
    if (box0) CheckBox(*box0, size0);
  }
};

PoseResult PoseEstimator::Impl::Regress(const Features& f0, const Features& f1,
                                        const cv::Matx33d& K0, const cv::Matx33d& K1,
                                        const std::optional<Box>& box0, bool attention) const {
  PoseResult r;
  r.num_keypoints0 = static_cast<int>(f0.size());
  r.num_keypoints1 = static_cast<int>(f1.size());
  r.keypoints0 = features::ToPoints(f0);
  r.keypoints1 = features::ToPoints(f1);
  for (const auto& [n, which] : {std::pair{r.num_keypoints0, 0}, std::pair{r.num_keypoints1, 1}}) {
    if (n == 0) {
      r.reason = internal::Concat("no keypoints in image ", which, " (flat or textureless?)");
      return r;
    }
  }
  RegressorPair pair{View(f0, K0), View(f1, K1), std::nullopt};
  if (box0) pair.box0 = Eigen::Vector4d(box0->x0, box0->y0, box0->x1, box0->y1);
  SRPOSE_CHECK(
      regressor->model()->options().intrinsic_calibration || (f0.width > 0 && f1.width > 0),
      "this checkpoint was trained without intrinsic calibration: it needs the image "
      "sizes (ViewFeatures::image_size of both views)");
  const Regression regression = regressor->Run({pair}, attention);
  const RegressedPose& p = regression.poses.front();
  r.regress_ms = regression.regress_ms;
  if (attention) {
    const torch::Tensor& att = p.attention01;
    r.attention01 = cv::Mat(static_cast<int>(att.size(0)), static_cast<int>(att.size(1)), CV_32F);
    std::copy_n(att.contiguous().data_ptr<float>(), att.numel(), r.attention01.ptr<float>());
  }
  r.used0.assign(p.used0.begin(), p.used0.end());
  r.num_used0 = static_cast<int>(r.used0.size());
  SetPose(p.T_0to1, &r);
  if (r.num_used0 == 0) {
    r.reason = "no keypoint of image 0 lies inside box0";
  } else if (!geometry::IsFinite(p.T_0to1)) {
    r.reason = "the model produced a non-finite pose";
  }
  r.valid = r.reason.empty();
  return r;
}

DetectorOverrides& DetectorOverrides::Set(const std::string& key, const std::string& value) {
  overrides_.push_back("detector." + key + "=" + value);
  return *this;
}
DetectorOverrides& DetectorOverrides::max_keypoints(int n) {
  return Set("max_keypoints", std::to_string(n));
}
DetectorOverrides& DetectorOverrides::threshold(double score) {
  std::ostringstream text;
  text << std::setprecision(17) << score;
  return Set("threshold", text.str());
}
DetectorOverrides& DetectorOverrides::resize(const std::string& wxh_or_none) {
  return Set("resize", wxh_or_none);
}
DetectorOverrides& DetectorOverrides::device(const std::string& device) {
  return Set("device", device);
}
DetectorOverrides& DetectorOverrides::precision(const std::string& fp32_or_bf16) {
  return Set("precision", fp32_or_bf16);
}
DetectorOverrides& DetectorOverrides::weights(const std::string& checkpoint) {
  return Set("weights", checkpoint);
}

PoseEstimator::PoseEstimator(const std::string& checkpoint,
                             const std::optional<DetectorOptions>& detector, Precision precision)
    : PoseEstimator(LoadCheckpoint(checkpoint), checkpoint, detector, precision) {}

namespace {
DetectorOptions OverriddenDetector(const Checkpoint& ck, const std::string& path,
                                   const DetectorOverrides& overrides) {
  ConfigSource user;
  ApplyOverrides(&user, overrides.overrides());
  return ServingDetector(ck, path, user);
}
}  // namespace

PoseEstimator::PoseEstimator(const std::string& checkpoint, const DetectorOverrides& overrides,
                             Precision precision) {
  const Checkpoint ck = LoadCheckpoint(checkpoint);
  *this = PoseEstimator(ck, checkpoint, OverriddenDetector(ck, checkpoint, overrides), precision);
}

PoseEstimator::PoseEstimator(const Checkpoint& ck, const std::string& path,
                             const std::optional<DetectorOptions>& detector, Precision precision)
    : impl_(std::make_unique<Impl>()) {
  const DetectorOptions options = detector ? *detector : RecordedDetector(ck, path);
  impl_->detector = MakeServingDetector(options, ck, path);
  impl_->detector_options = options;
  impl_->object_task = ck.model.object_task();
  impl_->descriptor_dim = ck.model.descriptor_dim;
  impl_->device = ParseDevice(options.DeviceName());
  CheckPrecision(precision, impl_->device, "precision");
  impl_->regressor =
      std::make_unique<Regressor>(LoadFrozenModel(ck, path, impl_->device), precision);
}

PoseEstimator::~PoseEstimator() = default;
PoseEstimator::PoseEstimator(PoseEstimator&&) noexcept = default;
PoseEstimator& PoseEstimator::operator=(PoseEstimator&&) noexcept = default;

PoseResult PoseEstimator::Impl::RunPair(const PairRequest& request, const BatchPlan& plan,
                                        size_t index, const BatchOptions& options) const {
  const ImageSlot& a = plan.images[plan.pair_images[index][0]];
  const ImageSlot& b = plan.images[plan.pair_images[index][1]];
  PoseResult r;
  try {
    for (const ImageSlot* slot : {&a, &b}) {
      if (slot->error) std::rethrow_exception(slot->error);
    }
    CheckCall(request.K0, request.K1, request.box0, cv::Size(a.features.width, a.features.height));
    r = Regress(a.features, b.features, request.K0, request.K1, request.box0, options.attention);
  } catch (const Error& e) {
    const std::string message = Prefixed(request.name, e.what());
    if (!options.skip_bad) throw Error(message);
    r = PoseResult{};
    r.refused = true;
    r.reason = message;
  }
  for (size_t s : plan.new_images[index]) {
    r.decode_ms += plan.images[s].decode_ms;
    r.detect_ms += plan.images[s].detect_ms;
  }
  return r;
}

void BatchOptions::Check() const {
  SRPOSE_CHECK(lookahead >= 0, "lookahead must be >= 0, got ", lookahead);
}

std::vector<PoseResult> PoseEstimator::EstimateBatch(
    const std::vector<PairRequest>& pairs, const BatchOptions& options,
    const std::function<void(size_t, const PoseResult&)>& on_result) const {
  options.Check();
  if (!options.skip_bad) {  // refuse a bad K or box before hours of detection, not at it
    for (const PairRequest& p : pairs) {
      try {
        impl_->CheckCall(p.K0, p.K1, p.box0, cv::Size());
      } catch (const Error& e) {
        throw Error(Prefixed(p.name, e.what()));
      }
    }
  }
  BatchPlan plan = PlanBatch(pairs);
  ImageLoader loader(&plan, *impl_->detector, impl_->device, options.lookahead);
  std::vector<PoseResult> results;
  results.reserve(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    loader.WaitFor(i);
    results.push_back(impl_->RunPair(pairs[i], plan, i, options));
    loader.Done(i);
    if (on_result) on_result(i, results.back());
  }
  return results;
}

PoseResult PoseEstimator::Estimate(const cv::Mat& image0, const cv::Matx33d& K0,
                                   const cv::Mat& image1, const cv::Matx33d& K1,
                                   const std::optional<Box>& box0) const {
  PairRequest request;
  request.pixels0 = image0, request.pixels1 = image1;
  request.K0 = K0, request.K1 = K1, request.box0 = box0;
  BatchOptions inline_options;
  inline_options.lookahead = 0;
  return EstimateBatch({request}, inline_options).front();
}

PoseResult PoseEstimator::EstimateFromFeatures(const ViewFeatures& view0, const cv::Matx33d& K0,
                                               const ViewFeatures& view1, const cv::Matx33d& K1,
                                               const std::optional<Box>& box0) const {
  impl_->CheckCall(K0, K1, box0, view0.image_size);
  const Features f0 = ToFeatures(view0, impl_->descriptor_dim, "view 0");
  const Features f1 = ToFeatures(view1, impl_->descriptor_dim, "view 1");
  return impl_->Regress(f0, f1, K0, K1, box0);
}

bool PoseEstimator::object_task() const { return impl_->object_task; }
int PoseEstimator::descriptor_dim() const { return impl_->descriptor_dim; }
const DetectorOptions& PoseEstimator::detector_options() const { return impl_->detector_options; }

}  // namespace srpose
