#include "srpose/geometry/pose_error.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "srpose/core/error.h"

namespace srpose::geometry {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kClipA = 0.99999f;

float DegreesF(float radians) { return radians * (180.0f / static_cast<float>(kPi)); }
double Degrees(double radians) { return radians * 180.0 / kPi; }

}  // namespace

ErrorPath ParseErrorPath(const std::string& name) {
  if (name == "a") return ErrorPath::kLightning;
  if (name == "b") return ErrorPath::kNumpy;
  SRPOSE_FAIL("error path must be 'a' (float32, Lightning) or 'b' (float64, numpy), got '", name,
              "'");
}

const char* ErrorPathName(ErrorPath path) { return path == ErrorPath::kLightning ? "a" : "b"; }

double PoseError::pose_deg() const {
  if (std::isnan(rot_deg) || std::isnan(t_deg)) return NAN;
  return std::max(rot_deg, t_deg);
}

float RotationErrorA(const Eigen::Matrix3d& R_pred, const Eigen::Matrix3d& R_gt) {
  const Eigen::Matrix3f product = R_pred.cast<float>().transpose() * R_gt.cast<float>();
  const float cos = (product.trace() - 1.0f) / 2.0f;
  return DegreesF(std::acos(std::clamp(cos, -kClipA, kClipA)));
}

float TranslationAngleA(const Eigen::Vector3d& t_pred, const Eigen::Vector3d& t_gt) {
  // As F.cosine_similarity: each vector divided by its norm clamped at 1e-8.
  const Eigen::Vector3f a = t_pred.cast<float>(), b = t_gt.cast<float>();
  const float cos = (a / std::max(a.norm(), 1e-8f)).dot(b / std::max(b.norm(), 1e-8f));
  return DegreesF(std::acos(std::clamp(cos, -kClipA, kClipA)));
}

double FoldTranslationAmbiguity(double t_deg) { return std::min(t_deg, 180.0 - t_deg); }

PoseError PoseErrorA(const Pose& pred, const Pose& gt) {
  PoseError e;
  e.rot_deg = RotationErrorA(pred.R, gt.R);
  // The fold happens on the float32 epoch tensor.
  const float t = TranslationAngleA(pred.t, gt.t);
  e.t_deg = std::min(t, 180.0f - t);
  return e;
}

PoseError PoseErrorB(const Pose& pred, const Pose& gt, bool nan_is_180, double ignore_gt_t_thr) {
  if (nan_is_180 && !IsFinite(pred)) return {180.0, 180.0};
  PoseError e;
  const double cos_t = pred.t.dot(gt.t) / (pred.t.norm() * gt.t.norm());
  e.t_deg = FoldTranslationAmbiguity(Degrees(std::acos(std::clamp(cos_t, -1.0, 1.0))));
  if (gt.t.norm() < ignore_gt_t_thr) e.t_deg = 0.0;
  const double cos_r = ((pred.R.transpose() * gt.R).trace() - 1.0) / 2.0;
  e.rot_deg = std::abs(Degrees(std::acos(std::clamp(cos_r, -1.0, 1.0))));
  return e;
}

PoseError ComputePoseError(ErrorPath path, const Pose& pred, const Pose& gt, bool nan_is_180) {
  return path == ErrorPath::kLightning ? PoseErrorA(pred, gt) : PoseErrorB(pred, gt, nan_is_180);
}

double TranslationDistance(const Pose& pred, const Pose& gt) { return (pred.t - gt.t).norm(); }

}  // namespace srpose::geometry
