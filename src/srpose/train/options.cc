#include "srpose/train/options.h"

namespace srpose {

void TrainerOptions::Check() const {
  CheckKey(epochs >= 1, "epochs", epochs, "must be >= 1");
  CheckKey(batch_size >= 1, "batch_size", batch_size, "must be >= 1");
  CheckKey(lr > 0 && lr < 1, "lr", lr, "must be in (0, 1)");
  CheckKey(detector_lr_scale > 0 && detector_lr_scale <= 100, "detector_lr_scale",
           detector_lr_scale, "must be in (0, 100]");
  CheckKey(pct_start > 0 && pct_start < 1, "pct_start", pct_start, "must be in (0, 1)");
  CheckKey(div_factor >= 1, "div_factor", div_factor, "must be >= 1");
  CheckKey(final_div_factor >= 1, "final_div_factor", final_div_factor, "must be >= 1");
  CheckKey(base_momentum > 0 && base_momentum <= max_momentum && max_momentum < 1, "base_momentum",
           base_momentum, "must satisfy 0 < base_momentum <= max_momentum < 1");
  CheckKey(beta1 >= 0 && beta1 < 1, "beta1", beta1, "must be in [0, 1)");
  CheckKey(weight_decay >= 0, "weight_decay", weight_decay, "must be >= 0");
  CheckKey(beta2 > 0 && beta2 < 1, "beta2", beta2, "must be in (0, 1)");
  CheckKey(eps > 0, "eps", eps, "must be > 0");
  CheckKey(grad_clip >= 0, "grad_clip", grad_clip, "must be >= 0");
  CheckKey(samples_per_subset >= 0, "samples_per_subset", samples_per_subset, "must be >= 0");
  CheckKey(log_every >= 1, "log_every", log_every, "must be >= 1");
  CheckKey(checkpoint_every >= 0, "checkpoint_every", checkpoint_every, "must be >= 0");
  CheckKey(val_pairs >= 0, "val_pairs", val_pairs, "must be >= 0");
  CheckKey(max_steps >= 0, "max_steps", max_steps, "must be >= 0");
  CheckKey(workers >= 0 && workers <= 64, "workers", workers, "must be in [0, 64] (0: the cores)");
  CheckKey(dist_timeout_s >= 1, "dist_timeout_s", dist_timeout_s, "must be >= 1");
}

}  // namespace srpose
