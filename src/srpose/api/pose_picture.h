// The epipolar picture of an estimated pose (viz::DrawEpipolarLines over a PoseResult):
// what `srpose infer --viz` writes and the Python module's draw_epipolar returns.
#pragma once

#include <opencv2/core.hpp>
#include <optional>

#include "srpose/srpose.h"

namespace srpose {

// Both images side by side with the keypoints and, for the chosen ones, the epipolar lines
// of the result's pose in the other image; with box0, the box and the keypoints the model
// kept (the others grey).
cv::Mat DrawPosePicture(const cv::Mat& image0, const cv::Mat& image1, const cv::Matx33d& K0,
                        const cv::Matx33d& K1, const std::optional<Box>& box0,
                        const PoseResult& result);

}  // namespace srpose
