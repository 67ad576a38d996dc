#include "srpose/metrics/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "srpose/core/error.h"

namespace srpose::metrics {
namespace {

// Sorted copy with NaN replaced by +inf.
std::vector<double> SortedFailuresLast(const std::vector<double>& values) {
  std::vector<double> sorted(values);
  for (double& v : sorted) {
    if (std::isnan(v)) v = std::numeric_limits<double>::infinity();
  }
  std::sort(sorted.begin(), sorted.end());
  return sorted;
}

double Trapezoid(const std::vector<double>& y, const std::vector<double>& x) {
  double area = 0;
  for (size_t i = 1; i < x.size(); ++i) area += (x[i] - x[i - 1]) * (y[i] + y[i - 1]) / 2.0;
  return area;
}

}  // namespace

double PoseAuc(const std::vector<double>& errors, double threshold) {
  SRPOSE_CHECK(threshold > 0 && std::isfinite(threshold), "pose AUC: threshold must be > 0, got ",
               threshold);
  if (errors.empty()) return 0.0;
  std::vector<double> e = SortedFailuresLast(errors);
  e.insert(e.begin(), 0.0);
  const double n = static_cast<double>(errors.size());
  const size_t k = std::lower_bound(e.begin(), e.end(), threshold) - e.begin();  // >= 1
  std::vector<double> x(e.begin(), e.begin() + k), y(k);
  for (size_t i = 0; i < k; ++i) y[i] = i / n;
  x.push_back(threshold);
  y.push_back(y.back());
  return Trapezoid(y, x) / threshold;
}

std::vector<double> PoseAucs(const std::vector<double>& errors,
                             const std::vector<double>& thresholds) {
  std::vector<double> aucs;
  for (double t : thresholds) aucs.push_back(PoseAuc(errors, t));
  return aucs;
}

double ThresholdAuc(const std::vector<double>& errors, double max_threshold, int steps) {
  SRPOSE_CHECK(max_threshold > 0 && steps >= 2, "threshold AUC: need max > 0 and >= 2 steps, got ",
               max_threshold, " and ", steps);
  if (errors.empty()) return 0.0;
  const std::vector<double> sorted = SortedFailuresLast(errors);
  std::vector<double> x(steps), acc(steps);
  for (int i = 0; i < steps; ++i) {
    // As numpy.linspace: start + i * step, the last value exactly `max_threshold`.
    x[i] = i + 1 == steps ? max_threshold : i * (max_threshold / (steps - 1));
    const size_t at_most = std::upper_bound(sorted.begin(), sorted.end(), x[i]) - sorted.begin();
    acc[i] = static_cast<double>(at_most) / sorted.size();
  }
  return Trapezoid(acc, x) / max_threshold;
}

double Mean(const std::vector<double>& values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (double v : values) sum += v;
  return sum / values.size();
}

double LowerMedian(const std::vector<double>& values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> sorted = SortedFailuresLast(values);
  return sorted[(sorted.size() - 1) / 2];
}

double NumpyMedian(const std::vector<double>& values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> sorted = SortedFailuresLast(values);
  const size_t n = sorted.size();
  return n % 2 ? sorted[n / 2] : (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0;
}

double FractionBelow(const std::vector<double>& values, double threshold) {
  if (values.empty()) return 0.0;
  const auto n =
      std::count_if(values.begin(), values.end(), [&](double v) { return v < threshold; });
  return static_cast<double>(n) / values.size();
}

double FractionAtMost(const std::vector<double>& values, double threshold) {
  if (values.empty()) return 0.0;
  const auto n =
      std::count_if(values.begin(), values.end(), [&](double v) { return v <= threshold; });
  return static_cast<double>(n) / values.size();
}

}  // namespace srpose::metrics
