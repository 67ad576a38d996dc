// The trainer's step log (train/step_log.h): the values of the steps between two rows are
// summed where they were computed and read once, with the means the host would compute,
// and a loss that is not finite is caught at the next read, naming its step.
#include "srpose/train/step_log.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>

#include "srpose/model/loss.h"

namespace srpose {
namespace {

LossTerms Step(float total, float rot_rad) {
  LossTerms t;
  t.total = torch::tensor(total);
  for (size_t i = 0; i < LossTermNames().size(); ++i)
    t.terms.push_back(torch::tensor(total / (i + 1)));
  t.err_rotation = torch::tensor({rot_rad, 3 * rot_rad});
  t.err_t_angle = torch::tensor({0.5f, 0.25f});
  t.err_translation = torch::tensor({1.0f, 2.0f});
  return t;
}

TEST(StepLog, ARowHoldsTheMeansOfItsStepsAndTheLogStartsOver) {
  StepLog log;
  log.Add(Step(2.0f, 0.1f), 8, 0);
  log.Add(Step(4.0f, 0.3f), 8, 1);
  EXPECT_EQ(log.steps(), 2);
  const MetricsRow row = log.TakeRow(0, 2, 1e-3, "run");
  EXPECT_EQ(row.phase, "train");
  EXPECT_EQ(row.step, 2);
  EXPECT_DOUBLE_EQ(row.loss, 3.0);
  ASSERT_EQ(row.loss_terms.size(), LossTermNames().size());
  for (size_t i = 0; i < row.loss_terms.size(); ++i) {
    // float32 terms summed in float64: the host's (a + b) / 2 of the same float values
    const double a = static_cast<double>(2.0f / (i + 1)), b = static_cast<double>(4.0f / (i + 1));
    EXPECT_DOUBLE_EQ(row.loss_terms[i], (a + b) / 2) << i;
  }
  const double rot0 = static_cast<double>(torch::tensor({0.1f, 0.3f}).mean().item<float>());
  const double rot1 = static_cast<double>(torch::tensor({0.3f, 0.9f}).mean().item<float>());
  EXPECT_DOUBLE_EQ(row.err_rot_deg, (rot0 * (180.0 / M_PI) + rot1 * (180.0 / M_PI)) / 2);
  EXPECT_DOUBLE_EQ(row.err_t_m, 1.5);
  EXPECT_GT(row.pairs_per_s, 0);
  EXPECT_EQ(log.steps(), 0);
  EXPECT_NO_THROW(log.CheckFinite("run"));  // nothing logged: nothing to read
}

TEST(StepLog, ALossThatIsNotFiniteIsCaughtAtTheNextReadNamingItsSteps) {
  StepLog one;
  one.Add(Step(std::numeric_limits<float>::quiet_NaN(), 0.1f), 4, 7);
  try {
    one.CheckFinite("runs/x");
    FAIL() << "NaN loss not caught";
  } catch (const DivergedError& e) {
    EXPECT_EQ(std::string(e.what()),
              "training diverged: the loss is not finite at step 7; the last good checkpoint is "
              "runs/x/last.ckpt (lower trainer.lr or set trainer.grad_clip)");
  }
  StepLog several;
  several.Add(Step(1.0f, 0.1f), 4, 10);
  several.Add(Step(std::numeric_limits<float>::infinity(), 0.1f), 4, 11);
  several.Add(Step(1.0f, 0.1f), 4, 12);
  EXPECT_THROW(several.TakeRow(0, 13, 1e-3, "runs/x"), DivergedError);
  try {
    several.CheckFinite("runs/x");
  } catch (const DivergedError& e) {
    EXPECT_NE(std::string(e.what()).find("at a step of 10-12"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srpose
