// The 1cycle learning-rate policy (Smith & Topin 2019) as PyTorch's OneCycleLR computes
// it, two phases: step 0 .. pct_start * total - 1 anneals lr / div_factor -> lr, then up to
// step total - 1 anneals lr -> lr / (div_factor * final_div_factor). Pure function of the
// step, so resuming needs no scheduler state.
#pragma once

#include <cstdint>

#include "srpose/train/options.h"

namespace srpose {

struct OneCycleValues {
  double lr;
  double beta1;  // AdamW beta1: cycled, or options.beta1 when not cycling
};

OneCycleValues OneCycle(const TrainerOptions& options, int64_t step, int64_t total_steps);

// The values for optimizer step `step` of a run of options.epochs x steps_per_epoch steps at
// options.schedule's interval: "step" anneals over every step; "epoch" holds, through
// epoch e, the value of point e of options.epochs, as the released OneCycleLR(epochs=E,
// steps_per_epoch=1) stepped once per epoch (Lightning's default interval).
OneCycleValues ScheduledOneCycle(const TrainerOptions& options, int64_t step,
                                 int64_t steps_per_epoch);

}  // namespace srpose
