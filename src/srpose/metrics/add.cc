#include "srpose/metrics/add.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "srpose/core/error.h"

namespace srpose::metrics {

KdTree3::KdTree3(Points3 points) : points_(std::move(points)) {
  index_.resize(points_.size());
  std::iota(index_.begin(), index_.end(), 0);
  axis_.assign(points_.size(), 0);
  Build(0, static_cast<int>(points_.size()));
}

void KdTree3::Build(int begin, int end) {
  if (end - begin <= 1) return;
  Eigen::Vector3d lo = points_[begin], hi = points_[begin];
  for (int i = begin; i < end; ++i) lo = lo.cwiseMin(points_[i]), hi = hi.cwiseMax(points_[i]);
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  // Sort an index permutation of the range so points_ and index_ move together.
  std::vector<int> order(end - begin);
  std::iota(order.begin(), order.end(), begin);
  const int mid = (begin + end) / 2;
  std::nth_element(order.begin(), order.begin() + (mid - begin), order.end(),
                   [&](int a, int b) { return points_[a][axis] < points_[b][axis]; });
  Points3 p(order.size());
  std::vector<int> idx(order.size());
  for (size_t i = 0; i < order.size(); ++i) p[i] = points_[order[i]], idx[i] = index_[order[i]];
  std::copy(p.begin(), p.end(), points_.begin() + begin);
  std::copy(idx.begin(), idx.end(), index_.begin() + begin);
  axis_[mid] = static_cast<int8_t>(axis);
  Build(begin, mid);
  Build(mid + 1, end);
}

void KdTree3::Search(int begin, int end, const Eigen::Vector3d& q, int* best,
                     double* best_d2) const {
  if (begin >= end) return;
  const int mid = (begin + end) / 2;
  const double d2 = (points_[mid] - q).squaredNorm();
  if (d2 < *best_d2) *best_d2 = d2, *best = mid;
  if (end - begin == 1) return;
  const int axis = axis_[mid];
  const double diff = q[axis] - points_[mid][axis];
  // Near side first; the far side only if the splitting plane is closer than the best.
  if (diff < 0) {
    Search(begin, mid, q, best, best_d2);
    if (diff * diff < *best_d2) Search(mid + 1, end, q, best, best_d2);
  } else {
    Search(mid + 1, end, q, best, best_d2);
    if (diff * diff < *best_d2) Search(begin, mid, q, best, best_d2);
  }
}

int KdTree3::Nearest(const Eigen::Vector3d& query, double* squared_distance) const {
  int best = -1;
  double best_d2 = std::numeric_limits<double>::infinity();
  Search(0, static_cast<int>(points_.size()), query, &best, &best_d2);
  if (squared_distance) *squared_distance = best_d2;
  return best < 0 ? -1 : index_[best];
}

double Add(const Points3& model, const geometry::Pose& pred, const geometry::Pose& gt) {
  SRPOSE_CHECK(!model.empty(), "ADD: the object model has no points");
  double sum = 0;
  for (const auto& p : model) sum += (pred(p) - gt(p)).norm();
  return sum / model.size();
}

double AddS(const Points3& model, const geometry::Pose& pred, const geometry::Pose& gt) {
  SRPOSE_CHECK(!model.empty(), "ADD-S: the object model has no points");
  if (!pred.R.allFinite() || !pred.t.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  Points3 predicted(model.size());
  for (size_t i = 0; i < model.size(); ++i) predicted[i] = pred(model[i]);
  const KdTree3 tree(std::move(predicted));
  double sum = 0;
  for (const auto& p : model) {
    double d2 = 0;
    tree.Nearest(gt(p), &d2);
    sum += std::sqrt(d2);
  }
  return sum / model.size();
}

}  // namespace srpose::metrics
