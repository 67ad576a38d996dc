#include "srpose/train/one_cycle.h"

#include <algorithm>
#include <cmath>

namespace srpose {
namespace {

double Anneal(const std::string& shape, double start, double end, double pct) {
  if (shape == "linear") return (end - start) * pct + start;
  return end + (start - end) / 2.0 * (std::cos(M_PI * pct) + 1.0);
}

}  // namespace

OneCycleValues OneCycle(const TrainerOptions& o, int64_t step, int64_t total_steps) {
  const double initial = o.lr / o.div_factor;
  const double final_lr = initial / o.final_div_factor;
  const double peak_step = o.pct_start * static_cast<double>(total_steps) - 1.0;
  const double last_step = static_cast<double>(total_steps) - 1.0;
  const double s = static_cast<double>(std::min<int64_t>(step, total_steps - 1));
  OneCycleValues v{};
  if (s <= peak_step || peak_step >= last_step) {
    const double pct = peak_step > 0 ? std::clamp(s / peak_step, 0.0, 1.0) : 1.0;
    v.lr = Anneal(o.anneal, initial, o.lr, pct);
    v.beta1 = Anneal(o.anneal, o.max_momentum, o.base_momentum, pct);
  } else {
    const double pct = (s - peak_step) / (last_step - peak_step);
    v.lr = Anneal(o.anneal, o.lr, final_lr, pct);
    v.beta1 = Anneal(o.anneal, o.base_momentum, o.max_momentum, pct);
  }
  if (!o.cycle_momentum) v.beta1 = o.beta1;
  return v;
}

OneCycleValues ScheduledOneCycle(const TrainerOptions& o, int64_t step, int64_t steps_per_epoch) {
  if (o.schedule == "epoch") return OneCycle(o, step / steps_per_epoch, o.epochs);
  return OneCycle(o, step, steps_per_epoch * o.epochs);
}

}  // namespace srpose
