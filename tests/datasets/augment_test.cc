#include "srpose/datasets/augment.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "testing/testing.h"

namespace srpose {
namespace {

cv::Mat Picture() {
  cv::Mat image(60, 80, CV_8UC3);
  for (int r = 0; r < image.rows; ++r) {
    for (int c = 0; c < image.cols; ++c) {
      image.at<cv::Vec3b>(r, c) = cv::Vec3b(3 * c, 4 * r, (r * c) % 256);
    }
  }
  return image;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d);
  return (m[0] + m[1] + m[2]) / 3;
}

AugmentOptions Only(double AugmentOptions::*field) {
  AugmentOptions o;
  o.motion_blur = o.color_jitter = o.jpeg = o.iso_noise = o.to_gray = 0;
  o.*field = 1;
  return o;
}

TEST(Augment, SeededAndDeterministic) {
  AugmentOptions all;
  all.motion_blur = all.color_jitter = all.jpeg = all.iso_noise = all.to_gray = 0.5;
  int changed = 0;
  for (uint64_t seed = 0; seed < 8; ++seed) {
    cv::Mat a = Picture(), b = Picture();
    std::mt19937_64 ra(seed), rb(seed);
    AugmentImage(&a, &ra, all);
    AugmentImage(&b, &rb, all);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << seed;
    EXPECT_EQ(a.size(), Picture().size());
    EXPECT_EQ(a.type(), CV_8UC3);
    changed += MeanAbsDiff(a, Picture()) > 0;
  }
  EXPECT_GT(changed, 4);
}

TEST(Augment, ProbabilityZeroLeavesTheImage) {
  AugmentOptions none;
  none.motion_blur = none.color_jitter = none.jpeg = none.iso_noise = none.to_gray = 0;
  cv::Mat image = Picture();
  std::mt19937_64 rng(1);
  AugmentImage(&image, &rng, none);
  EXPECT_EQ(cv::norm(image, Picture(), cv::NORM_INF), 0);
}

TEST(Augment, EachTransformDoesWhatItSays) {
  std::mt19937_64 rng(3);
  cv::Mat gray = Picture();
  AugmentImage(&gray, &rng, Only(&AugmentOptions::to_gray));
  std::vector<cv::Mat> ch;
  cv::split(gray, ch);
  EXPECT_EQ(cv::norm(ch[0], ch[1], cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(ch[1], ch[2], cv::NORM_INF), 0);

  // Quality 99-100 is nearly lossless on smooth content (chroma is still subsampled).
  cv::Mat smooth(60, 80, CV_8UC3), jpeg;
  for (int r = 0; r < smooth.rows; ++r) {
    for (int c = 0; c < smooth.cols; ++c) smooth.at<cv::Vec3b>(r, c) = cv::Vec3b(3 * c, 4 * r, 90);
  }
  smooth.copyTo(jpeg);
  AugmentImage(&jpeg, &rng, Only(&AugmentOptions::jpeg));
  EXPECT_LT(MeanAbsDiff(jpeg, smooth), 2.0);

  for (auto field :
       {&AugmentOptions::motion_blur, &AugmentOptions::color_jitter, &AugmentOptions::iso_noise}) {
    double total = 0;
    for (int k = 0; k < 4; ++k) {
      cv::Mat image = Picture();
      AugmentImage(&image, &rng, Only(field));
      total += MeanAbsDiff(image, Picture());
    }
    EXPECT_GT(total, 0.5);
  }
}

// ISO noise on a gray picture (saturation 0: the hue noise changes nothing, gray stays gray):
// a pixel of lightness L rises by k / 255 * (1 - L) with k ~ Poisson(std(L) * 255 *
// intensity), intensity in [0.1, 0.5]; a Poisson's variance equals its mean.
TEST(Augment, IsoNoiseLightnessNoiseIsPoisson) {
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar::all(200));
  image.colRange(0, 80).setTo(cv::Scalar::all(50));  // std(L) = 75 / 255
  for (uint64_t seed : {11, 12, 13}) {
    cv::Mat noisy = image.clone();
    std::mt19937_64 rng(seed);
    AugmentImage(&noisy, &rng, Only(&AugmentOptions::iso_noise));
    double sum = 0, squares = 0;
    for (int r = 0; r < noisy.rows; ++r) {
      for (int c = 0; c < 80; ++c) {
        const cv::Vec3b v = noisy.at<cv::Vec3b>(r, c);
        ASSERT_TRUE(v[0] == v[1] && v[1] == v[2]) << r << " " << c;
        const double k = (v[0] - 50) / (1 - 50 / 255.0);
        sum += k;
        squares += k * k;
      }
    }
    const double n = 120 * 80, mean = sum / n, var = squares / n - mean * mean;
    EXPECT_GT(mean, 0.9 * 7.5) << seed;
    EXPECT_LT(mean, 1.1 * 37.5) << seed;
    EXPECT_NEAR(var / mean, 1.0, 0.1) << seed << ": mean " << mean << " variance " << var;
  }
}

TEST(Augment, OptionsAreProbabilities) {
  AugmentOptions o;
  EXPECT_EQ(o.motion_blur, 0.25);
  EXPECT_EQ(o.to_gray, 0.1);
  o.jpeg = 1.5;
  EXPECT_THROW(o.Check(), ConfigError);
}

}  // namespace
}  // namespace srpose
