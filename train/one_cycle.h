// The 1cycle learning-rate policy (Smith & Topin 2019) as PyTorch's OneCycleLR computes
// it, two phases: step 0 .. pct_start * total - 1 anneals lr / div_factor -> lr, then up to
// step total - 1 anneals lr -> lr / (div_factor * final_div_factor). Pure function of the
// step, so resuming needs no scheduler state.
#pragma once

#include <cstdint>

#include "train/options.h"

namespace srpose {

struct OneCycleValues {
  double lr;
  double beta1;  // AdamW beta1: cycled, or options.beta1 when not cycling
};

OneCycleValues OneCycle(const TrainerOptions& options, int64_t step, int64_t total_steps);

}  // namespace srpose
