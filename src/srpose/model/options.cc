#include "srpose/model/options.h"

namespace srpose {

void ModelOptions::Check() const {
  CheckKey(n_layers >= 1 && n_layers <= 64, "n_layers", n_layers, "must be in [1, 64]");
  CheckKey(num_heads >= 1 && num_heads <= 64, "num_heads", num_heads, "must be in [1, 64]");
  CheckKey(d_model >= 1 && d_model <= 4096 && d_model % num_heads == 0, "d_model", d_model,
           "must be a multiple of num_heads in [1, 4096]");
  CheckKey(descriptor_dim >= 0 && descriptor_dim <= 4096, "descriptor_dim", descriptor_dim,
           "must be in [0, 4096] (0: from the detector)");
  CheckKey(cross_init_logit >= 0 && cross_init_logit <= 100, "cross_init_logit", cross_init_logit,
           "must be in [0, 100]");
  CheckKey(task == "scene" || task == "object", "task", task, "must be scene or object");
}

}  // namespace srpose
