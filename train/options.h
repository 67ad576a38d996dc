// Options of the training loop (config section `trainer`).
#pragma once

#include <string>

#include "srpose/core/config.h"

namespace srpose {

struct TrainerOptions {
  int epochs = 500;
  int batch_size = 32;
  double lr = 2e-4;  // max LR of the 1cycle policy
  int64_t seed = 0;

  template <class V>
  void Visit(V& v) {
    v.Field("epochs", epochs, "training epochs");
    v.Field("batch_size", batch_size, "pairs per step (per process)");
    v.Field("lr", lr, "maximum learning rate of the 1cycle policy");
    v.Field("seed", seed, "seed of every random choice");
  }
  void Check() const {
    CheckKey(epochs >= 1, "epochs", epochs, "must be >= 1");
    CheckKey(batch_size >= 1, "batch_size", batch_size, "must be >= 1");
    CheckKey(lr > 0 && lr < 1, "lr", lr, "must be in (0, 1)");
  }
};

}  // namespace srpose
