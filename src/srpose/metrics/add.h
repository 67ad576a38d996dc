// ADD and ADD-S of a relative pose on an object model (docs/DATA.md 9.4).
//
// Quirk kept from the released evaluation: the relative transform T_0to1 is applied to
// the model points P in OBJECT-MODEL coordinates (not to the object placed in camera 0):
//   ADD   = mean_p || pred(p) - gt(p) ||
//   ADD-S = mean_p min_q || gt(p) - pred(q) ||   (exact nearest)
// No symmetry lists and no diameter criterion; metres in, metres out. NaN poses give NaN.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "srpose/geometry/pose.h"

namespace srpose::metrics {

using Points3 = std::vector<Eigen::Vector3d>;

double Add(const Points3& model, const geometry::Pose& pred, const geometry::Pose& gt);
double AddS(const Points3& model, const geometry::Pose& pred, const geometry::Pose& gt);

// Exact nearest-neighbour search in 3-D: a balanced k-d tree stored in one permuted array
// (median split on the axis of largest extent).
class KdTree3 {
 public:
  explicit KdTree3(Points3 points);
  // Index (into the points given to the constructor) of a nearest point; -1 when empty.
  int Nearest(const Eigen::Vector3d& query, double* squared_distance = nullptr) const;
  size_t size() const { return points_.size(); }

 private:
  void Build(int begin, int end);
  void Search(int begin, int end, const Eigen::Vector3d& q, int* best, double* best_d2) const;

  Points3 points_;            // permuted into tree order
  std::vector<int> index_;    // original index of points_[i]
  std::vector<int8_t> axis_;  // split axis of the node whose median sits at i
};

}  // namespace srpose::metrics
