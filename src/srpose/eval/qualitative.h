// Qualitative pictures of one pair, one PNG per method under <dir>/qualitative/:
//  * epipolar lines of the predicted pose (top) and of the ground truth (below), drawn from
//    the method's keypoints (viz/epipolar.h);
//  * object task: the object's 3-D box placed in camera 0 (at the box centre's depth, from
//    the depth map when there is one, else from the model's extent and the box width) and
//    projected into image 1 with the predicted (red) and true (green) pose;
//  * SRPose: keypoints coloured by last-layer cross-attention (view 0: attention mass it
//    sends, view 1: mass it receives; blue low, red high).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "srpose/datasets/pair.h"
#include "srpose/eval/results.h"

namespace srpose::eval {

struct MethodTrace;

// Writes <dir>/qualitative/pair<index>_<method>.png for every method of the pair.
void WriteQualitative(const std::string& dir, size_t index, const PairSample& sample,
                      const std::vector<std::pair<PairResult, MethodTrace>>& results);

// The 8 corners of the object box in camera-0 coordinates (empty without a box or points).
std::vector<Eigen::Vector3d> ObjectBoxInCamera0(const PairSample& sample);

}  // namespace srpose::eval
