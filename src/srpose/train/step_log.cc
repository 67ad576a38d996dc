#include "srpose/train/step_log.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>

namespace srpose {
namespace {

torch::Tensor Value(const torch::Tensor& t) { return t.detach().to(torch::kFloat64).view({1}); }

std::vector<double> ToHost(const torch::Tensor& sums) {
  const auto host = sums.to(torch::kCPU).contiguous();
  return {host.data_ptr<double>(), host.data_ptr<double>() + host.numel()};
}

}  // namespace

void StepLog::Add(const LossTerms& terms, int64_t pairs, int64_t step) {
  std::vector<torch::Tensor> v{Value(terms.total)};
  for (const auto& t : terms.terms) v.push_back(Value(t));
  v.push_back(Value(terms.err_rotation.mean()) * (180.0 / M_PI));
  v.push_back(Value(terms.err_t_angle.mean()) * (180.0 / M_PI));
  v.push_back(Value(terms.err_translation.mean()));
  v.push_back(Value(torch::isfinite(terms.total.detach()).logical_not()));
  const auto row = torch::cat(v);
  sums_ = sums_.defined() ? sums_ + row : row;
  if (steps_ == 0) first_step_ = step;
  ++steps_;
  pairs_ += pairs;
}

double StepLog::PairsPerSecond() const {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - since_).count();
  return pairs_ / std::max(1e-9, s);
}

void StepLog::CheckFinite(const std::string& out_dir) const {
  if (steps_ > 0) ThrowIfNotFinite(ToHost(sums_).back(), out_dir);
}

void StepLog::ThrowIfNotFinite(double not_finite, const std::string& out_dir) const {
  if (not_finite == 0) return;
  const int64_t last = first_step_ + steps_ - 1;
  throw DivergedError(
      "training diverged: the loss is not finite at " +
      (steps_ == 1 ? "step " + std::to_string(last)
                   : "a step of " + std::to_string(first_step_) + "-" + std::to_string(last)) +
      "; the last good checkpoint is " + out_dir +
      "/last.ckpt (lower trainer.lr or set trainer.grad_clip)");
}

MetricsRow StepLog::TakeRow(int64_t epoch, int64_t step, double lr, const std::string& out_dir) {
  const std::vector<double> sums = ToHost(sums_);  // the one copy (and wait) of the row
  ThrowIfNotFinite(sums.back(), out_dir);
  const double n = static_cast<double>(steps_);
  const size_t terms = LossTermNames().size();
  MetricsRow row;
  row.epoch = epoch, row.step = step, row.lr = lr, row.loss = sums[0] / n;
  for (size_t i = 0; i < terms; ++i) row.loss_terms.push_back(sums[1 + i] / n);
  row.err_rot_deg = sums[1 + terms] / n;
  row.err_t_deg = sums[2 + terms] / n;
  row.err_t_m = sums[3 + terms] / n;
  row.pairs_per_s = PairsPerSecond();
  *this = StepLog{};
  return row;
}

}  // namespace srpose
