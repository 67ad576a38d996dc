// Summary statistics of per-pair errors (docs/DATA.md 9.2, 9.3, 9.4).
//
// Failures are represented by +inf errors; NaN errors are treated as +inf (a failure) by
// every function here, so one bad pair can never make a summary NaN except the mean.
#pragma once

#include <vector>

namespace srpose::metrics {

// Pose AUC of LoFTR / SuperGlue (9.2): e = [0] + sorted errors, recall r_i = i / N;
// k = #{e < tau} (left insertion index); AUC = trapz([r_0..r_{k-1}, r_{k-1}],
// [e_0..e_{k-1}, tau]) / tau. A fraction in [0, 1]; 0 for no errors.
double PoseAuc(const std::vector<double>& errors, double threshold);
std::vector<double> PoseAucs(const std::vector<double>& errors,
                             const std::vector<double>& thresholds);

// Continuous AUC of ADD / ADD-S (9.4): `steps` thresholds evenly spaced in [0, max]
// inclusive (1000 over 0..0.1 m in the paper), acc(tau) = fraction with error <= tau,
// AUC = trapz(acc, thresholds) / max. A fraction in [0, 1].
double ThresholdAuc(const std::vector<double>& errors, double max_threshold = 0.1,
                    int steps = 1000);

double Mean(const std::vector<double>& values);  // NaN for no values; inf propagates
// torch.median: the lower middle value for even N (sorted[(N - 1) / 2]); NaN if empty.
double LowerMedian(const std::vector<double>& values);
// numpy.median: the mean of the two middle values for even N; NaN if empty.
double NumpyMedian(const std::vector<double>& values);
// Fraction with value < threshold (strict); NaN counts as not below. 0 if empty.
double FractionBelow(const std::vector<double>& values, double threshold);
// Fraction with value <= threshold. 0 if empty.
double FractionAtMost(const std::vector<double>& values, double threshold);

}  // namespace srpose::metrics
