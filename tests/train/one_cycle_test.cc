#include "srpose/train/one_cycle.h"

#include <gtest/gtest.h>

#include <cmath>

namespace srpose {
namespace {

TEST(OneCycle, LearningRatesAtKnownSteps) {
  TrainerOptions o;
  o.lr = 1e-3;
  o.pct_start = 0.3;
  o.div_factor = 25;
  o.final_div_factor = 1e4;
  const int64_t total = 101;  // peak at step 0.3 * 101 - 1 = 29.3
  const double initial = 1e-3 / 25, final_lr = initial / 1e4;
  EXPECT_NEAR(OneCycle(o, 0, total).lr, initial, 1e-15);
  EXPECT_NEAR(OneCycle(o, 100, total).lr, final_lr, 1e-15);
  // Half-way up the warm-up (pct 0.5): the cosine midpoint (initial + max) / 2.
  const double peak = 0.3 * 101 - 1;
  TrainerOptions half = o;
  EXPECT_NEAR(OneCycle(half, 0, total).beta1, 0.95, 1e-12);
  // Step 29 is just before the peak: pct = 29 / 29.3.
  const double pct = 29.0 / peak;
  EXPECT_NEAR(OneCycle(o, 29, total).lr, 1e-3 + (initial - 1e-3) / 2 * (std::cos(M_PI * pct) + 1),
              1e-15);
  // Down phase: step 65 has pct (65 - 29.3) / (100 - 29.3).
  const double pct2 = (65 - peak) / (100 - peak);
  EXPECT_NEAR(OneCycle(o, 65, total).lr,
              final_lr + (1e-3 - final_lr) / 2 * (std::cos(M_PI * pct2) + 1), 1e-15);
  // The LR rises monotonically to the peak and then falls; beta1 moves the other way.
  for (int64_t s = 1; s < total; ++s) {
    const auto a = OneCycle(o, s - 1, total), b = OneCycle(o, s, total);
    if (s <= 29) {
      EXPECT_GT(b.lr, a.lr) << s;
      EXPECT_LT(b.beta1, a.beta1) << s;
    } else if (s >= 31) {
      EXPECT_LT(b.lr, a.lr) << s;
      EXPECT_GT(b.beta1, a.beta1) << s;
    }
  }
  EXPECT_NEAR(OneCycle(o, 100, total).beta1, 0.95, 1e-12);
}

TEST(OneCycle, LinearAnnealAndFixedMomentum) {
  TrainerOptions o;
  o.lr = 0.01;
  o.anneal = "linear";
  o.cycle_momentum = false;
  o.pct_start = 0.5;
  const int64_t total = 11;  // peak at 4.5
  EXPECT_NEAR(OneCycle(o, 2, total).lr, 0.01 / 25 + (0.01 - 0.01 / 25) * 2 / 4.5, 1e-15);
  EXPECT_DOUBLE_EQ(OneCycle(o, 2, total).beta1, 0.9);
}

}  // namespace
}  // namespace srpose
