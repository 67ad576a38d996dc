#include "srpose/features/detector.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/checkpoint_file.h"
#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/precision.h"
#include "srpose/features/registry.h"

namespace srpose {
namespace features {

void CheckImage(const cv::Mat& image, const std::string& what) {
  SRPOSE_CHECK(!image.empty(), what, ": empty image");
  const int depth = image.depth(), channels = image.channels();
  SRPOSE_CHECK(depth == CV_8U || depth == CV_16U || depth == CV_32F, what,
               ": unsupported pixel depth (OpenCV depth ", depth,
               "); expected 8-bit, 16-bit or float");
  SRPOSE_CHECK(channels == 1 || channels == 3 || channels == 4, what, ": ", channels,
               " channels; expected gray, BGR or BGRA");
  SRPOSE_CHECK(image.cols >= 8 && image.rows >= 8, what, ": image is ", image.cols, "x", image.rows,
               "; the detectors need at least 8x8 pixels");
}

cv::Mat ResizeForDetector(const cv::Mat& image, std::pair<int, int> target) {
  if (target.first == 0 || (image.cols == target.first && image.rows == target.second)) {
    return image;
  }
  cv::Mat resized;
  cv::resize(image, resized, cv::Size(target.first, target.second), 0, 0, cv::INTER_LINEAR);
  return resized;
}

cv::Mat ToGrayFloat(const cv::Mat& image) {
  const double scale = image.depth() == CV_8U    ? 1.0 / 255
                       : image.depth() == CV_16U ? 1.0 / 65535
                                                 : 1.0;
  cv::Mat value;
  image.convertTo(value, CV_MAKETYPE(CV_32F, image.channels()), scale);
  if (value.channels() == 1) return value.isContinuous() ? value : value.clone();
  std::vector<cv::Mat> bgr;
  cv::split(value, bgr);
  cv::Mat gray = 0.299f * bgr[2] + 0.587f * bgr[1] + 0.114f * bgr[0];
  return gray;
}

bool IsFlat(const cv::Mat& gray) {
  double low = 0, high = 0;
  cv::minMaxLoc(gray, &low, &high);
  return low == high;
}

std::vector<cv::Point2f> ToPoints(const Features& f) {
  std::vector<cv::Point2f> out;
  if (f.size() == 0) return out;
  const auto k = f.keypoints.to(torch::kCPU, torch::kFloat32).contiguous();
  const float* p = k.data_ptr<float>();
  for (int64_t i = 0; i < k.size(0); ++i) out.emplace_back(p[2 * i], p[2 * i + 1]);
  return out;
}

Features NoFeatures(int descriptor_dim, const cv::Size& size) {
  Features f;
  f.keypoints = torch::zeros({0, 2});
  f.scores = torch::zeros({0});
  f.descriptors = torch::zeros({0, descriptor_dim});
  f.width = size.width;
  f.height = size.height;
  return f;
}

torch::Tensor ScaleToOriginal(const torch::Tensor& keypoints, const cv::Size& used,
                              const cv::Size& original) {
  if (used == original) return keypoints.contiguous();
  const auto scale = torch::tensor({static_cast<float>(original.width) / used.width,
                                    static_cast<float>(original.height) / used.height});
  return (keypoints * scale).contiguous();
}

std::string HashHex(const std::string& bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char out[17];
  std::snprintf(out, sizeof(out), "%016llx", static_cast<unsigned long long>(h));
  return out;
}

std::string HashTensors(const TensorMap& tensors) {
  std::string bytes;
  for (const auto& [name, tensor] : tensors) {
    const auto t = tensor.detach().to(torch::kCPU).contiguous();
    std::ostringstream head;
    head << name << ' ' << t.scalar_type() << ' ' << t.sizes() << '\n';
    bytes += head.str();
    bytes.append(static_cast<const char*>(t.data_ptr()), t.numel() * t.element_size());
  }
  return HashHex(bytes);
}

}  // namespace features

std::unique_ptr<Detector> MakeDetector(const DetectorOptions& options, const TensorMap& weights) {
  options.Check();
  return DetectorNamed(options.name).make(options, weights);
}

TensorMap LoadExtractorWeights(const std::string& path) {
  const CheckpointDict top = ReadCheckpointFile(path);
  SRPOSE_CHECK(top.Has("extractor"), path, ": has no extractor (SuperPoint) weights");
  const TensorMap out = top.Sub("extractor").Tensors();
  SRPOSE_CHECK(!out.empty(), path, ": has no extractor (SuperPoint) weights");
  return out;
}

void CheckDetectorServesCheckpoint(const DetectorOptions& detector,
                                   const std::string& trained_features, int descriptor_dim,
                                   const std::string& checkpoint) {
  SRPOSE_CHECK(trained_features == kKeypointLevelFeatures || detector.name == trained_features,
               checkpoint, ": trained on ", trained_features, " features, but the detector is ",
               detector.name, " (set detector.name=", trained_features, ")");
  SRPOSE_CHECK(detector.DescriptorDim() == descriptor_dim, checkpoint, ": expects ", descriptor_dim,
               "-d descriptors, the ", detector.name, " detector gives ", detector.DescriptorDim());
}

TensorMap ChooseSuperPointWeights(const TensorMap& checkpoint_extractor, bool fine_tuned,
                                  const std::string& weights_path, const std::string& checkpoint) {
  if (fine_tuned && !checkpoint_extractor.empty()) {
    if (!weights_path.empty()) {
      spdlog::info("{}: using its fine-tuned SuperPoint weights, not detector.weights {}",
                   checkpoint, weights_path);
    }
    return checkpoint_extractor;
  }
  return weights_path.empty() ? checkpoint_extractor : LoadExtractorWeights(weights_path);
}

cv::Mat ReadImage(const std::string& path) {
  std::error_code ec;
  SRPOSE_CHECK(std::filesystem::is_regular_file(path, ec), path, ": no such image file");
  SRPOSE_CHECK(std::filesystem::file_size(path, ec) > 0, path, ": empty image file");
  // OpenCV and libpng report what they cannot read on stderr (std::cerr and fprintf); that
  // text becomes the reason of the one error line instead. stderr is global, so decoders
  // take turns.
  static std::mutex stderr_mutex;
  cv::Mat image;
  std::string why, decoder_log;
  {
    const std::lock_guard<std::mutex> lock(stderr_mutex);
    std::cerr.flush();
    std::fflush(stderr);
    FILE* log = std::tmpfile();
    const int saved = ::dup(2);
    if (log && saved >= 0) ::dup2(::fileno(log), 2);
    try {
      image = cv::imread(path, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      why = e.err;
    }
    std::cerr.flush();
    std::fflush(stderr);
    if (saved >= 0) ::dup2(saved, 2), ::close(saved);
    if (log) {
      std::rewind(log);
      char line[512] = {0};
      if (std::fgets(line, sizeof line, log)) decoder_log = line;
      std::fclose(log);
    }
  }
  if (!decoder_log.empty() && decoder_log.back() == '\n') decoder_log.pop_back();
  if (why.empty()) why = decoder_log;
  SRPOSE_CHECK(!image.empty(), path, ": cannot decode image (",
               why.empty() ? "corrupt or unsupported format" : why, ")");
  return image;
}

std::string DeviceFingerprint(const std::string& fingerprint, const torch::Device& device) {
  if (!device.is_cuda()) return fingerprint;
  return fingerprint + "cuda_float32: " + CudaFloat32Precision() + "\n";
}

}  // namespace srpose
