#include "datasets/augment.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/error.h"

namespace srpose {

namespace {

double Uniform(std::mt19937_64* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}

bool Happens(std::mt19937_64* rng, double p) { return p > 0 && Uniform(rng, 0, 1) < p; }

void MotionBlur(cv::Mat* image, std::mt19937_64* rng) {
  const int k = 3 + 2 * std::uniform_int_distribution<int>(0, 2)(*rng);
  std::uniform_int_distribution<int> coord(0, k - 1);
  cv::Mat kernel = cv::Mat::zeros(k, k, CV_32F);
  const cv::Point a(coord(*rng), coord(*rng)), b(coord(*rng), coord(*rng));
  cv::line(kernel, a, b, cv::Scalar(1.0), 1);
  kernel /= cv::sum(kernel)[0];
  cv::filter2D(*image, *image, -1, kernel);
}

void Brightness(cv::Mat* f, double factor) { *f *= factor; }

void Contrast(cv::Mat* f, double factor) {
  cv::Mat gray;
  cv::cvtColor(*f, gray, cv::COLOR_BGR2GRAY);
  const double mean = cv::mean(gray)[0];
  *f = (*f - cv::Scalar::all(mean)) * factor + cv::Scalar::all(mean);
}

void Saturation(cv::Mat* f, double factor) {
  cv::Mat gray, gray3;
  cv::cvtColor(*f, gray, cv::COLOR_BGR2GRAY);
  cv::cvtColor(gray, gray3, cv::COLOR_GRAY2BGR);
  *f = gray3 + (*f - gray3) * factor;
}

// shift in fractions of the hue circle.
void Hue(cv::Mat* f, double shift) {
  cv::Mat clipped, hsv;
  cv::max(cv::min(*f, 255.0), 0.0, clipped);
  cv::cvtColor(clipped / 255.0, hsv, cv::COLOR_BGR2HSV);  // float: H in degrees
  for (int r = 0; r < hsv.rows; ++r) {
    auto* row = hsv.ptr<cv::Vec3f>(r);
    for (int c = 0; c < hsv.cols; ++c) {
      row[c][0] = static_cast<float>(std::fmod(row[c][0] + shift * 360.0 + 360.0, 360.0));
    }
  }
  cv::cvtColor(hsv, *f, cv::COLOR_HSV2BGR);
  *f *= 255.0;
}

void ColorJitter(cv::Mat* image, std::mt19937_64* rng) {
  const double b = Uniform(rng, 0.8, 1.2), c = Uniform(rng, 0.8, 1.2);
  const double s = Uniform(rng, 0.8, 1.2), h = Uniform(rng, -0.2, 0.2);
  std::array<int, 4> order = {0, 1, 2, 3};
  std::shuffle(order.begin(), order.end(), *rng);
  cv::Mat f;
  image->convertTo(f, CV_32FC3);
  for (const int op : order) {
    if (op == 0) Brightness(&f, b);
    if (op == 1) Contrast(&f, c);
    if (op == 2) Saturation(&f, s);
    if (op == 3) Hue(&f, h);
  }
  f.convertTo(*image, CV_8UC3);  // saturating
}

void Jpeg(cv::Mat* image, std::mt19937_64* rng) {
  const int quality = std::uniform_int_distribution<int>(99, 100)(*rng);
  std::vector<uchar> bytes;
  cv::imencode(".jpg", *image, bytes, {cv::IMWRITE_JPEG_QUALITY, quality});
  *image = cv::imdecode(bytes, cv::IMREAD_COLOR);
}

void IsoNoise(cv::Mat* image, std::mt19937_64* rng) {
  const double color_shift = Uniform(rng, 0.01, 0.05), intensity = Uniform(rng, 0.1, 0.5);
  cv::Mat f, hls;
  image->convertTo(f, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(f, hls, cv::COLOR_BGR2HLS);  // H degrees, L and S in [0, 1]
  cv::Scalar mean, stddev;
  cv::meanStdDev(hls, mean, stddev);
  const double lambda = std::max(stddev[1] * 255.0 * intensity, 1e-6);
  std::poisson_distribution<int> luminance(lambda);
  std::normal_distribution<double> hue(0.0, color_shift * 360.0 * intensity);
  for (int r = 0; r < hls.rows; ++r) {
    auto* row = hls.ptr<cv::Vec3f>(r);
    for (int c = 0; c < hls.cols; ++c) {
      row[c][0] = static_cast<float>(std::fmod(row[c][0] + hue(*rng) + 720.0, 360.0));
      row[c][1] += static_cast<float>(luminance(*rng) / 255.0 * (1.0 - row[c][1]));
    }
  }
  cv::cvtColor(hls, f, cv::COLOR_HLS2BGR);
  f.convertTo(*image, CV_8UC3, 255.0);
}

void ToGray(cv::Mat* image) {
  cv::Mat gray;
  cv::cvtColor(*image, gray, cv::COLOR_BGR2GRAY);
  cv::cvtColor(gray, *image, cv::COLOR_GRAY2BGR);
}

}  // namespace

void AugmentImage(cv::Mat* bgr, std::mt19937_64* rng, const AugmentOptions& options) {
  SRPOSE_CHECK(!bgr->empty() && bgr->type() == CV_8UC3,
               "augmentation needs an 8-bit 3-channel image, got type ", bgr->type());
  if (Happens(rng, options.motion_blur)) MotionBlur(bgr, rng);
  if (Happens(rng, options.color_jitter)) ColorJitter(bgr, rng);
  if (Happens(rng, options.jpeg)) Jpeg(bgr, rng);
  if (Happens(rng, options.iso_noise)) IsoNoise(bgr, rng);
  if (Happens(rng, options.to_gray)) ToGray(bgr);
}

cv::Mat LoadViewImage(const PairView& view) {
  if (!view.image.empty()) return view.image;
  const cv::Mat image = cv::imread(view.image_path, cv::IMREAD_COLOR);
  SRPOSE_CHECK(!image.empty(), view.image_path, ": missing or unreadable image");
  return image;
}

}  // namespace srpose
