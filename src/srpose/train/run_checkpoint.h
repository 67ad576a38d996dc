// What a training checkpoint holds beyond the model (docs/MODEL.md, the `train` entry): the
// AdamW moments by parameter name (independent of tensor addresses), and the run folder's
// hygiene on start.
#pragma once

#include <torch/torch.h>

#include <string>
#include <utility>
#include <vector>

#include "srpose/model/checkpoint.h"

namespace srpose {

using NamedParameters = std::vector<std::pair<std::string, torch::Tensor>>;

// adamw.<name>.exp_avg, .exp_avg_sq (tensors) and .step (values) of every stepped parameter.
void SaveOptimizer(const NamedParameters& params, torch::optim::AdamW& optimizer, Checkpoint* ck);

// The reverse, on each parameter's device; a parameter never stepped has no entries. Throws
// naming `what` on an incomplete or mis-shaped state.
void LoadOptimizer(const NamedParameters& params, torch::optim::AdamW& optimizer,
                   const Checkpoint& ck, const std::string& what);

// Writes a kill -9 interrupted leave "<file>.tmp.<pid>" behind (never read); a run that
// starts or resumes in the folder clears them.
void RemoveStaleTemporaries(const std::string& dir);

}  // namespace srpose
