#include "srpose/metrics/statistics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "srpose/core/error.h"

namespace srpose::metrics {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(PoseAuc, AllErrorsUnderTheThreshold) {
  // e = [0, 1, 2, 3, 4], r = [0, .25, .5, .75, 1]; tau = 5 keeps all 5, then (5, 1):
  // trapz = .125 + .375 + .625 + .875 + 1 = 3, / 5 = 0.6.
  EXPECT_NEAR(PoseAuc({4, 2, 3, 1}, 5), 0.6, 1e-12);
}

TEST(PoseAuc, ThresholdInsideTheErrors) {
  // tau = 2.5: k = 3 entries (0, 1, 2) < 2.5; x = [0, 1, 2, 2.5], y = [0, .25, .5, .5]:
  // .125 + .375 + .25 = .75, / 2.5 = 0.3.
  EXPECT_NEAR(PoseAuc({1, 2, 3, 4}, 2.5), 0.3, 1e-12);
  // An error exactly at tau is not counted (strict): x = [0, 5], y = [0, 0].
  EXPECT_EQ(PoseAuc({5}, 5), 0.0);
}

TEST(PoseAuc, EdgeCases) {
  EXPECT_EQ(PoseAuc({10, 20}, 5), 0.0);  // nothing under the threshold
  EXPECT_EQ(PoseAuc({}, 5), 0.0);
  // All zero: x = [0, 0, 0, 0, 5], y = [0, 1/3, 2/3, 1, 1] -> area 5 * 1 -> 1.
  EXPECT_NEAR(PoseAuc({0, 0, 0}, 5), 1.0, 1e-12);
  // Infinite (failed) errors sort last: e = [0, 1, inf], r = [0, .5, 1]; tau = 5 ->
  // x = [0, 1, 5], y = [0, .5, .5]: .25 + 2 = 2.25, / 5 = 0.45. NaN counts as inf.
  EXPECT_NEAR(PoseAuc({kInf, 1}, 5), 0.45, 1e-12);
  EXPECT_NEAR(PoseAuc({NAN, 1}, 5), 0.45, 1e-12);
  EXPECT_THROW(PoseAuc({1}, 0), Error);
  const auto aucs = PoseAucs({1, 2, 3, 4}, {2.5, 5});
  ASSERT_EQ(aucs.size(), 2u);
  EXPECT_NEAR(aucs[0], 0.3, 1e-12);
  EXPECT_NEAR(aucs[1], 0.6, 1e-12);
}

TEST(ThresholdAuc, StepFunctionIntegrals) {
  EXPECT_NEAR(ThresholdAuc({0.0}), 1.0, 1e-12);  // acc = 1 at every threshold (0 <= 0)
  // 0.05: acc jumps from 0 (x_499 = 0.04995) to 1 (x_500 = 0.05005); area =
  // step * (0.5 + 499) with step = 0.1 / 999, i.e. exactly 0.05 -> AUC 0.5.
  EXPECT_NEAR(ThresholdAuc({0.05}), 0.5, 1e-12);
  // 0.1 is counted only at the last threshold (<= inclusive): step * 0.5 / 0.1 = 1/1998.
  EXPECT_NEAR(ThresholdAuc({0.1}), 1.0 / 1998, 1e-12);
  EXPECT_EQ(ThresholdAuc({0.2, kInf, NAN}), 0.0);
  EXPECT_NEAR(ThresholdAuc({0.0, 0.2}), 0.5, 1e-12);  // half the pairs always below
  EXPECT_EQ(ThresholdAuc({}), 0.0);
}

TEST(Statistics, MeansMediansAndStrictAccuracy) {
  EXPECT_DOUBLE_EQ(Mean({1, 2, 3}), 2.0);
  EXPECT_EQ(Mean({1, kInf}), kInf);
  EXPECT_TRUE(std::isnan(Mean({})));
  // Even N: torch takes the lower middle, numpy averages the two middle values.
  EXPECT_EQ(LowerMedian({3, 1, 2, 4}), 2.0);
  EXPECT_EQ(NumpyMedian({3, 1, 2, 4}), 2.5);
  EXPECT_EQ(LowerMedian({5, 1, 3}), 3.0);
  EXPECT_EQ(NumpyMedian({5, 1, 3}), 3.0);
  EXPECT_EQ(LowerMedian({NAN, 1}), 1.0);  // NaN sorts as +inf
  EXPECT_EQ(NumpyMedian({NAN, 1}), kInf);
  // Strict <: 30 is not under 30.
  EXPECT_EQ(FractionBelow({1, 30, 29.9, kInf}, 30), 0.5);
  EXPECT_EQ(FractionAtMost({1, 30, 29.9, kInf}, 30), 0.75);
  EXPECT_EQ(FractionBelow({NAN}, 30), 0.0);
  EXPECT_EQ(FractionBelow({}, 30), 0.0);
}

}  // namespace
}  // namespace srpose::metrics
