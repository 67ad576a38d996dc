// Photometric training augmentation (docs/DATA.md 8), OpenCV, seeded.
//
// Each transform is decided independently, in this order, with its probability: motion
// blur (odd kernel 3..7, a random line through the kernel), colour jitter (brightness,
// contrast, saturation factors in [0.8, 1.2] and a hue shift in [-0.2, 0.2] of the full
// circle, in random order), JPEG re-compression (quality 99..100), ISO noise (hue shift
// ~ N(0, 360 color_shift intensity) degrees, luminance Poisson noise of the image's
// luminance spread times intensity) and to-gray (replicated to 3 channels). Only geometry-
// free transforms: poses and intrinsics are untouched. Loaders mark the samples it applies
// to (PairSample::augment: Matterport and map-free training pairs); the two views get
// independent draws.
#pragma once

#include <opencv2/core.hpp>
#include <random>

#include "srpose/core/config.h"
#include "srpose/datasets/pair.h"

namespace srpose {

struct AugmentOptions {
  double motion_blur = 0.25;
  double color_jitter = 0.25;
  double jpeg = 0.25;
  double iso_noise = 0.25;
  double to_gray = 0.1;

  template <class V>
  void Visit(V& v) {
    v.Field("motion_blur", motion_blur, "probability of motion blur");
    v.Field("color_jitter", color_jitter, "probability of colour jitter");
    v.Field("jpeg", jpeg, "probability of JPEG re-compression (quality 99-100)");
    v.Field("iso_noise", iso_noise, "probability of ISO noise");
    v.Field("to_gray", to_gray, "probability of conversion to gray");
  }
  void Check() const {
    for (const auto& [key, p] : {std::pair{"motion_blur", motion_blur},
                                 {"color_jitter", color_jitter},
                                 {"jpeg", jpeg},
                                 {"iso_noise", iso_noise},
                                 {"to_gray", to_gray}}) {
      CheckKey(p >= 0 && p <= 1, key, p, "must be a probability in [0, 1]");
    }
  }
};

// Augments an 8-bit 3-channel BGR image in place.
void AugmentImage(cv::Mat* bgr, std::mt19937_64* rng, const AugmentOptions& options);

// The view's image as 8-bit BGR: the in-memory one if set, else decoded from image_path
// (throws naming the file when it is missing or unreadable).
cv::Mat LoadViewImage(const PairView& view);

}  // namespace srpose
