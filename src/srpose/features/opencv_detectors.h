// SIFT (Lowe 2004) and ORB (Rublee et al. 2011) from OpenCV, behind the Detector interface.
//
// SIFT: 128-d descriptors as OpenCV computes them, or RootSIFT (Arandjelovic & Zisserman
// 2012: L1-normalise, then square root, so the L2 norm is 1) with root_sift. ORB: the 256
// descriptor bits unpacked to +-1/16 (unit L2 norm; cosine = 1 - 2 hamming / 256). Scores
// are OpenCV's keypoint responses; keypoints are sorted by response and the top
// max_keypoints kept after the threshold and border filters (nms_radius is not used).
#pragma once

#include <memory>

#include "srpose/features/detector.h"

namespace srpose {

std::unique_ptr<Detector> MakeSiftDetector(const DetectorOptions& options);
std::unique_ptr<Detector> MakeOrbDetector(const DetectorOptions& options);

namespace features {
// RootSIFT of raw SIFT descriptors [N, 128] (rows L1-normalised, then square-rooted).
torch::Tensor RootSift(const torch::Tensor& descriptors);
// ORB bytes [N, 32] uint8 -> [N, 256] float32 of +-1/16, bit b of byte i at 8 i + b.
torch::Tensor UnpackOrbBits(const torch::Tensor& bytes);
}  // namespace features

}  // namespace srpose
