// metrics.csv: its columns (the loss terms' follow model/loss.h), a lossless round trip, and
// bad files refused naming the line.
#include "srpose/train/metrics_log.h"

#include <gtest/gtest.h>

#include <cmath>

#include "srpose/core/error.h"
#include "srpose/model/loss.h"

namespace srpose {
namespace {

// The header scripts (sweep.py, compare) and users read; it must not change by accident.
constexpr const char* kHeader =
    "phase,epoch,step,lr,loss,loss_rotation_angle,loss_translation_angle,loss_translation,"
    "loss_translation_direction,err_rot_deg,err_t_deg,err_t_m,pairs_per_s,val_auc5,val_auc10,"
    "val_auc20,val_median_rot_deg,val_median_t_deg,val_median_t_m\n";

MetricsLog TwoRows() {
  MetricsLog log;
  MetricsRow train;
  train.epoch = 0, train.step = 10, train.lr = 1e-4, train.loss = 0.123456789f;
  train.loss_terms = {0.1, 0.2, 0.3, 1.0 / 3};
  train.err_rot_deg = 12.5, train.err_t_deg = 30, train.err_t_m = 0.5, train.pairs_per_s = 8;
  log.Add(train);
  MetricsRow val;
  val.phase = "val", val.epoch = 0, val.step = 10, val.loss = 0.2;
  val.val_auc5 = 1, val.val_auc10 = 2, val.val_auc20 = 3;
  val.val_median_rot_deg = 9, val.val_median_t_deg = 8, val.val_median_t_m = 0.25;
  log.Add(val);
  return log;
}

TEST(MetricsLog, ColumnsFollowTheLossTermsAndValRowsLeaveThemEmpty) {
  const std::string csv = TwoRows().Csv();
  ASSERT_EQ(csv.substr(0, csv.find('\n') + 1), kHeader);
  EXPECT_EQ(LossTermNames().size(), 4u);  // the four loss_ columns above
  EXPECT_NE(
      csv.find("\ntrain,0,10,0.0001,0.123456791,0.1,0.2,0.3,0.333333333,12.5,30,0.5,8,,,,,,\n"),
      std::string::npos)
      << csv;
  EXPECT_NE(csv.find("\nval,0,10,0,0.2,,,,,,,,,1,2,3,9,8,0.25\n"), std::string::npos) << csv;
}

TEST(MetricsLog, RoundTripsThroughItsCsv) {
  const std::string csv = TwoRows().Csv();
  const MetricsLog back = MetricsLog::FromCsv(csv, "metrics.csv");
  ASSERT_EQ(back.rows().size(), 2u);
  EXPECT_EQ(back.Csv(), csv);
  EXPECT_DOUBLE_EQ(back.rows()[0].loss_terms[3], 0.333333333);
  EXPECT_TRUE(std::isnan(back.rows()[1].loss_terms[0]));
}

TEST(MetricsLog, BadLinesAreRefusedNamingTheFileAndLine) {
  const std::string csv = TwoRows().Csv();
  std::string bad = csv;
  bad.replace(bad.find("0.2,0.3"), 3, "abc");
  try {
    MetricsLog::FromCsv(bad, "run/metrics.csv");
    FAIL() << "accepted " << bad;
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "run/metrics.csv: metrics line 2: 'abc' is not a number");
  }
  EXPECT_THROW(MetricsLog::FromCsv(std::string(kHeader) + "test,0,1\n", "m.csv"), Error);
}

}  // namespace
}  // namespace srpose
