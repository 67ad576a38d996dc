#include "srpose/train/metrics_log.h"

#include <cmath>
#include <map>
#include <sstream>

#include "srpose/core/error.h"
#include "srpose/model/loss.h"

namespace srpose {
namespace {

// A numeric column: a field of the row, or (value null) loss term `term`.
struct Column {
  std::string name;
  double MetricsRow::*value = nullptr;
  size_t term = 0;
};

// Every numeric column after phase, epoch and step, in file order.
const std::vector<Column>& Columns() {
  static const std::vector<Column> columns = [] {
    std::vector<Column> c = {{"lr", &MetricsRow::lr}, {"loss", &MetricsRow::loss}};
    for (size_t i = 0; i < LossTermNames().size(); ++i) {
      c.push_back({"loss_" + LossTermNames()[i], nullptr, i});
    }
    for (const auto& [name, value] : std::vector<std::pair<const char*, double MetricsRow::*>>{
             {"err_rot_deg", &MetricsRow::err_rot_deg},
             {"err_t_deg", &MetricsRow::err_t_deg},
             {"err_t_m", &MetricsRow::err_t_m},
             {"pairs_per_s", &MetricsRow::pairs_per_s},
             {"val_auc5", &MetricsRow::val_auc5},
             {"val_auc10", &MetricsRow::val_auc10},
             {"val_auc20", &MetricsRow::val_auc20},
             {"val_median_rot_deg", &MetricsRow::val_median_rot_deg},
             {"val_median_t_deg", &MetricsRow::val_median_t_deg},
             {"val_median_t_m", &MetricsRow::val_median_t_m}}) {
      c.push_back({name, value});
    }
    return c;
  }();
  return columns;
}

double Get(const MetricsRow& r, const Column& c) {
  if (c.value) return r.*c.value;
  return c.term < r.loss_terms.size() ? r.loss_terms[c.term] : MetricsRow::kNone;
}

void Set(MetricsRow* r, const Column& c, double v) {
  if (c.value) {
    r->*c.value = v;
    return;
  }
  if (r->loss_terms.size() <= c.term) r->loss_terms.resize(c.term + 1, MetricsRow::kNone);
  r->loss_terms[c.term] = v;
}

std::string Cell(double v) {
  if (std::isnan(v)) return "";
  std::ostringstream s;
  s.precision(9);  // a float32 loss exactly: per-step parity with the released training
  s << v;
  return s.str();
}

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, ',')) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.push_back("");
  return cells;
}

double ParseCell(const std::string& cell, const std::string& what, size_t line) {
  if (cell.empty()) return MetricsRow::kNone;
  try {
    size_t used = 0;
    const double v = std::stod(cell, &used);
    if (used == cell.size()) return v;
  } catch (const std::exception&) {
  }
  SRPOSE_FAIL(what, ": metrics line ", line, ": '", cell, "' is not a number");
}

}  // namespace

std::string MetricsLog::Csv() const {
  std::string text = "phase,epoch,step";
  for (const Column& c : Columns()) text += "," + c.name;
  text += "\n";
  for (const MetricsRow& r : rows_) {
    text += r.phase + "," + std::to_string(r.epoch) + "," + std::to_string(r.step);
    for (const Column& c : Columns()) text += "," + Cell(Get(r, c));
    text += "\n";
  }
  return text;
}

MetricsLog MetricsLog::FromCsv(const std::string& text, const std::string& what) {
  std::istringstream in(text);
  std::string line;
  MetricsLog log;
  std::getline(in, line);
  if (line.rfind("phase,", 0) != 0) {  // rows only (checkpoints before the typed log)
    in = std::istringstream(text);
    line = MetricsLog().Csv();
    line.pop_back();
  }
  const std::vector<std::string> header = Split(line);
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < header.size(); ++i) index[header[i]] = i;
  for (const char* key : {"phase", "epoch", "step"}) {
    SRPOSE_CHECK(index.count(key), what, ": metrics header lacks '", key, "'");
  }
  for (size_t number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const std::vector<std::string> cells = Split(line);
    const auto cell = [&](const std::string& key) {
      const auto it = index.find(key);
      return it == index.end() || it->second >= cells.size() ? std::string() : cells[it->second];
    };
    MetricsRow row;
    row.phase = cell("phase");
    SRPOSE_CHECK(row.phase == "train" || row.phase == "val", what, ": metrics line ", number,
                 ": phase '", row.phase, "'");
    const double epoch = ParseCell(cell("epoch"), what, number);
    const double step = ParseCell(cell("step"), what, number);
    SRPOSE_CHECK(std::isfinite(epoch) && std::isfinite(step), what, ": metrics line ", number,
                 " has no epoch or step");
    row.epoch = static_cast<int64_t>(epoch);
    row.step = static_cast<int64_t>(step);
    for (const Column& c : Columns()) Set(&row, c, ParseCell(cell(c.name), what, number));
    log.Add(row);
  }
  return log;
}

}  // namespace srpose
