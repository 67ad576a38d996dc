#include "srpose/train/run_checkpoint.h"

#include <filesystem>

#include "srpose/core/error.h"
#include "srpose/core/torch_compat.h"

namespace srpose {

namespace fs = std::filesystem;

void RemoveStaleTemporaries(const std::string& dir) {
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    const size_t at = name.rfind(".tmp.");
    if (at == std::string::npos || at + 5 == name.size()) continue;
    if (name.find_first_not_of("0123456789", at + 5) != std::string::npos) continue;
    std::error_code ec;
    fs::remove(entry.path(), ec);
  }
}

void SaveOptimizer(const NamedParameters& params, torch::optim::AdamW& optimizer, Checkpoint* ck) {
  auto& state = optimizer.state();
  for (const auto& [name, param] : params) {
    auto it = state.find(OptimizerStateKey(param));
    if (it == state.end()) continue;
    const auto& s = static_cast<const torch::optim::AdamWParamState&>(*it->second);
    ck->train_tensors["adamw." + name + ".exp_avg"] = s.exp_avg();
    ck->train_tensors["adamw." + name + ".exp_avg_sq"] = s.exp_avg_sq();
    ck->train_values["adamw." + name + ".step"] = s.step();
  }
}

void LoadOptimizer(const NamedParameters& params, torch::optim::AdamW& optimizer,
                   const Checkpoint& ck, const std::string& what) {
  auto& state = optimizer.state();
  for (const auto& [name, param] : params) {
    const std::string key = "adamw." + name;
    auto avg = ck.train_tensors.find(key + ".exp_avg");
    if (avg == ck.train_tensors.end()) continue;  // never stepped
    auto sq = ck.train_tensors.find(key + ".exp_avg_sq");
    auto step = ck.train_values.find(key + ".step");
    SRPOSE_CHECK(sq != ck.train_tensors.end() && step != ck.train_values.end(), what,
                 ": incomplete optimizer state for ", name);
    SRPOSE_CHECK(avg->second.sizes() == param.sizes(), what, ": optimizer state of ", name,
                 " has the wrong shape");
    auto s = std::make_unique<torch::optim::AdamWParamState>();
    s->step(step->second);
    s->exp_avg(avg->second.to(param.device()).clone());
    s->exp_avg_sq(sq->second.to(param.device()).clone());
    state[OptimizerStateKey(param)] = std::move(s);
  }
}

}  // namespace srpose
