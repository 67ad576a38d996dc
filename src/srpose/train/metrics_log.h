// The training history: one typed row per logged training interval and per validation,
// written as metrics.csv and kept in checkpoints (resume continues it).
//
// Columns (a cell is empty where the row's phase has no value):
//   phase, epoch, step, lr, loss, then for train rows the loss terms (loss_<name>, one per
//   model/loss.h LossTermNames()), mean errors and pairs/s, for val rows the AUCs (percent)
//   and medians.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace srpose {

struct MetricsRow {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  std::string phase = "train";  // "train" or "val"
  int64_t epoch = 0, step = 0;
  double lr = 0, loss = 0;
  // Train rows: means over the interval; the loss terms in LossTermNames() order (empty or
  // short: no value).
  std::vector<double> loss_terms;
  double err_rot_deg = kNone, err_t_deg = kNone, err_t_m = kNone, pairs_per_s = kNone;
  // Val rows.
  double val_auc5 = kNone, val_auc10 = kNone, val_auc20 = kNone, val_median_rot_deg = kNone,
         val_median_t_deg = kNone, val_median_t_m = kNone;
};

class MetricsLog {
 public:
  void Add(const MetricsRow& row) { rows_.push_back(row); }
  const std::vector<MetricsRow>& rows() const { return rows_; }
  // The header line and one line per row (9 significant digits).
  std::string Csv() const;
  // Reads what Csv wrote (the header names the columns); `what` names it in errors.
  static MetricsLog FromCsv(const std::string& text, const std::string& what);

 private:
  std::vector<MetricsRow> rows_;
};

}  // namespace srpose
