// ADD and ADD-S of a relative pose on an object model (docs/DATA.md 9.4).
//
// Quirk kept from the released evaluation: the relative transform T_0to1 is applied to
// the model points P in OBJECT-MODEL coordinates (not to the object placed in camera 0):
//   ADD   = mean_p || (R_pred p + t_pred) - (R_gt p + t_gt) ||
//   ADD-S = mean_p min_q || (R_gt p + t_gt) - (R_pred q + t_pred) ||   (exact nearest)
// No symmetry lists and no diameter criterion; metres in, metres out. NaN poses give NaN.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace srpose::metrics {

using Points3 = std::vector<Eigen::Vector3d>;

double Add(const Points3& model, const Eigen::Matrix3d& R_pred, const Eigen::Vector3d& t_pred,
           const Eigen::Matrix3d& R_gt, const Eigen::Vector3d& t_gt);
double AddS(const Points3& model, const Eigen::Matrix3d& R_pred, const Eigen::Vector3d& t_pred,
            const Eigen::Matrix3d& R_gt, const Eigen::Vector3d& t_gt);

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
