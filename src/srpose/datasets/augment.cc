#include "srpose/datasets/augment.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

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

// The transforms below run on bands of rows with buffers of one band: whole-image float
// temporaries (15 MB each at 1296 x 968) made the loader page-fault and miss the cache more
// than it computed.
constexpr int kBandRows = 16;

template <class F>
void ForBands(const cv::Mat& image, F&& f) {
  for (int r = 0; r < image.rows; r += kBandRows) {
    f(image.rowRange(r, std::min(image.rows, r + kBandRows)));
  }
}

void Brightness(cv::Mat* f, double factor) { f->convertTo(*f, -1, factor); }

// (f - mean) * factor + mean with the mean of the gray image.
void Contrast(cv::Mat* f, double factor) {
  cv::Mat gray;
  double sum = 0;
  ForBands(*f, [&](const cv::Mat& band) {
    cv::cvtColor(band, gray, cv::COLOR_BGR2GRAY);
    sum += cv::sum(gray)[0];
  });
  const double mean = sum / static_cast<double>(f->total());
  f->convertTo(*f, -1, factor, mean * (1 - factor));
}

// gray + (f - gray) * factor.
void Saturation(cv::Mat* f, double factor) {
  cv::Mat gray, gray3;
  ForBands(*f, [&](cv::Mat band) {
    cv::cvtColor(band, gray, cv::COLOR_BGR2GRAY);
    cv::cvtColor(gray, gray3, cv::COLOR_GRAY2BGR);
    cv::addWeighted(band, factor, gray3, 1 - factor, 0, band);
  });
}

// An angle in degrees brought into [0, 360) (the shifts are far below a turn, so a
// compare and an add replace fmod, which dominated the per-pixel loops).
float WrapDegrees(float h) {
  if (h < 0) h += 360.0f;
  if (h >= 360.0f) h -= 360.0f;
  return h;
}

// shift in fractions of the hue circle.
void Hue(cv::Mat* f, double shift) {
  const auto degrees = static_cast<float>(shift * 360.0);
  cv::Mat clipped, hsv;
  ForBands(*f, [&](cv::Mat band) {
    cv::min(band, 255.0, clipped);
    cv::max(clipped, 0.0, clipped);
    clipped.convertTo(clipped, -1, 1.0 / 255.0);
    cv::cvtColor(clipped, hsv, cv::COLOR_BGR2HSV);  // float: H in degrees
    for (int r = 0; r < hsv.rows; ++r) {
      auto* row = hsv.ptr<cv::Vec3f>(r);
      for (int c = 0; c < hsv.cols; ++c) row[c][0] = WrapDegrees(row[c][0] + degrees);
    }
    cv::cvtColor(hsv, clipped, cv::COLOR_HSV2BGR);
    clipped.convertTo(band, -1, 255.0);
  });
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

// Exact Poisson(lambda) draws by the inverse CDF from uniforms in [0, 1): the CDF up to
// where its tail is below 1e-12, and a guide table (the first k whose CDF reaches j / M)
// from which a draw is usually found in one compare.
class PoissonSampler {
 public:
  explicit PoissonSampler(double lambda) {
    double p = std::exp(-lambda), sum = 0;
    for (int k = 0; sum < 1 - 1e-12 && k < lambda + 40 * std::sqrt(lambda) + 40; ++k) {
      sum += p;
      cdf_.push_back(sum);
      p *= lambda / (k + 1);
    }
    cdf_.back() = 1.0;  // the truncated tail goes to the last value
    guide_.resize(kGuide);
    size_t k = 0;
    for (int j = 0; j < kGuide; ++j) {
      while (cdf_[k] < static_cast<double>(j) / kGuide) ++k;
      guide_[j] = static_cast<uint32_t>(k);
    }
  }
  int Draw(double u) const {
    size_t k = guide_[static_cast<size_t>(u * kGuide)];
    while (cdf_[k] <= u) ++k;  // smallest k with u < CDF(k)
    return static_cast<int>(k);
  }

 private:
  static constexpr int kGuide = 1024;
  std::vector<double> cdf_;
  std::vector<uint32_t> guide_;
};

// The population standard deviation of HLS lightness, (max + min) / 2 of B, G, R in [0, 1],
// in exact integer sums.
double LightnessStd(const cv::Mat& bgr) {
  int64_t sum = 0, squares = 0;
  for (int r = 0; r < bgr.rows; ++r) {
    const auto* row = bgr.ptr<cv::Vec3b>(r);
    for (int c = 0; c < bgr.cols; ++c) {
      const int v = std::max({row[c][0], row[c][1], row[c][2]}) +
                    std::min({row[c][0], row[c][1], row[c][2]});  // 2 * 255 * L
      sum += v;
      squares += v * v;
    }
  }
  const double n = static_cast<double>(bgr.total()), mean = sum / n;
  return std::sqrt(std::max(0.0, squares / n - mean * mean)) / 510.0;
}

// Per pixel: hue += N(0, color_shift * 360 * intensity) degrees, lightness L += k / 255 *
// (1 - L) with k ~ Poisson(std(L) * 255 * intensity). The draws come from a generator
// seeded by `rng` (so the same seed gives the same noise): OpenCV's vectorised fills and
// the Poisson inverse CDF, where one std:: distribution call per pixel was 0.2 s on a
// 1296 x 968 image.
void IsoNoise(cv::Mat* image, std::mt19937_64* rng) {
  const double color_shift = Uniform(rng, 0.01, 0.05), intensity = Uniform(rng, 0.1, 0.5);
  const PoissonSampler luminance(std::max(LightnessStd(*image) * 255.0 * intensity, 1e-6));
  const double sigma = color_shift * 360.0 * intensity;
  cv::RNG noise(static_cast<uint64_t>((*rng)()));
  cv::Mat f, hls, hue, uniform;
  ForBands(*image, [&](cv::Mat band) {
    band.convertTo(f, CV_32FC3, 1.0 / 255.0);
    cv::cvtColor(f, hls, cv::COLOR_BGR2HLS);  // H degrees, L and S in [0, 1]
    hue.create(band.size(), CV_32F);
    uniform.create(band.size(), CV_64F);
    noise.fill(hue, cv::RNG::NORMAL, 0.0, sigma);
    noise.fill(uniform, cv::RNG::UNIFORM, 0.0, 1.0);
    for (int r = 0; r < hls.rows; ++r) {
      auto* row = hls.ptr<cv::Vec3f>(r);
      const float* h = hue.ptr<float>(r);
      const double* u = uniform.ptr<double>(r);
      for (int c = 0; c < hls.cols; ++c) {
        row[c][0] = WrapDegrees(row[c][0] + h[c]);
        row[c][1] += static_cast<float>(luminance.Draw(u[c]) / 255.0 * (1.0 - row[c][1]));
      }
    }
    cv::cvtColor(hls, f, cv::COLOR_HLS2BGR);
    f.convertTo(band, CV_8UC3, 255.0);
  });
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
