// Angular errors of a relative pose (docs/DATA.md 9.1). Poses are T_0to1 = (R_0to1, t_0to1),
// X1 = R X0 + t; the prediction is compared against the ground truth directly.
//
// Two implementations exist in the released code and give slightly different numbers:
//  (a) the Lightning path (eval.py, training validation): float32 arithmetic, cosines
//      clipped to +-0.99999 before arccos, translation-direction error folded at the end,
//      e_t <- min(e_t, 180 - e_t). Used for SRPose rows.
//      Floor: the clip bound is cast to float32 (0.99999f = 1 - 168 * 2^-24), so both errors
//      are floored at acos(0.99999f) = 0.25641 deg (the float64 bound would give 0.25623
//      deg, which float32 arithmetic cannot produce).
//  (b) the numpy path (relative_pose_error, baselines): float64, clip +-1, same fold;
//      for baselines a NaN pose (failed solver) scores 180 deg on both errors.
#pragma once

#include <Eigen/Core>
#include <string>

#include "srpose/geometry/pose.h"

namespace srpose::geometry {

enum class ErrorPath { kLightning, kNumpy };  // (a), (b)

// "a" / "b" <-> ErrorPath; anything else throws srpose::Error.
ErrorPath ParseErrorPath(const std::string& name);
const char* ErrorPathName(ErrorPath path);

struct PoseError {
  double rot_deg = 0;       // rotation angle of R_pred^T R_gt
  double t_deg = 0;         // translation direction angle, folded: in [0, 90]
  double pose_deg() const;  // max(rot_deg, t_deg); NaN if either is NaN
};

// Path (a), float32. The translation angle is returned unfolded by TranslationAngleA.
float RotationErrorA(const Eigen::Matrix3d& R_pred, const Eigen::Matrix3d& R_gt);
float TranslationAngleA(const Eigen::Vector3d& t_pred, const Eigen::Vector3d& t_gt);
// The epoch-end ambiguity fold min(e, 180 - e) (same formula on both paths).
double FoldTranslationAmbiguity(double t_deg);
PoseError PoseErrorA(const Pose& pred, const Pose& gt);

// Path (b), float64. ignore_gt_t_thr: e_t = 0 when |t_gt| < it (SRPose passes 0: never).
// nan_is_180 (baselines): a non-finite prediction scores 180 on both errors.
PoseError PoseErrorB(const Pose& pred, const Pose& gt, bool nan_is_180 = false,
                     double ignore_gt_t_thr = 0.0);

PoseError ComputePoseError(ErrorPath path, const Pose& pred, const Pose& gt,
                           bool nan_is_180 = false);

// ||t_pred - t_gt||_2 (metres, SfM units on MegaDepth).
double TranslationDistance(const Pose& pred, const Pose& gt);

}  // namespace srpose::geometry
