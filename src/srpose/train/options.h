// Options of the training loop (config section `trainer`).
//
// The schedule is PyTorch's OneCycleLR (two phases, cosine annealing by default): the LR
// rises from lr / div_factor to lr over the first pct_start of the steps, then falls to
// lr / (div_factor * final_div_factor); with cycle_momentum, AdamW's beta1 moves the
// opposite way between max_momentum and base_momentum. `schedule` picks the interval:
// every optimizer step, or once per epoch as the released model was trained.
#pragma once

#include <string>

#include "srpose/core/config.h"

namespace srpose {

struct TrainerOptions {
  int epochs = 500;
  int batch_size = 32;
  double lr = 2e-4;  // max LR of the 1cycle policy
  // Detector weights (detector.trainable) follow the same schedule times this factor.
  double detector_lr_scale = 0.1;
  int64_t seed = 0;
  double pct_start = 0.3;
  std::string schedule = "step";  // 1cycle interval: "step" or "epoch"
  double div_factor = 25.0;
  double final_div_factor = 1e4;
  std::string anneal = "cos";
  bool cycle_momentum = true;
  double base_momentum = 0.85;
  double max_momentum = 0.95;
  double beta1 = 0.9;  // used when cycle_momentum is off
  double weight_decay = 0.01;
  double beta2 = 0.999;
  double eps = 1e-8;
  double grad_clip = 0.0;      // max gradient norm; 0 = off
  int samples_per_subset = 0;  // per-scene draws per epoch; 0 = the dataset's own rule
  bool shuffle = true;         // false: every epoch is the pairs in order (datasets/sampler.h)
  int log_every = 10;          // steps between metrics.csv rows
  int checkpoint_every = 0;    // epochs between epoch_XXXX.ckpt files; 0 = only last / best
  int val_pairs = 0;           // validation pairs per epoch; 0 = the whole split
  int max_steps = 0;           // stop after this many steps in total; 0 = no limit
  int workers = 0;             // feature loading threads; 0 = the cores (per local process)
  // Prepare batch k + 1 on a background thread while step k runs (not with a trainable
  // detector, whose forward needs the weights step k changes); the batches are the same.
  bool prefetch = true;
  // fp32, tf32 (CUDA's TF32 matmuls) or bf16 (autocast; fp32 weights and AdamW state);
  // core/precision.h.
  std::string precision = "fp32";
  // Keep only each layer's inputs for backward and rerun the layer there (SRPoseImpl::
  // set_recompute_layers): the paper's batch 32 x 1024 step then fits a 24 GiB machine.
  bool recompute_layers = false;
  // CPU float32 attention (SRPoseImpl::set_attention): "fused" (the kernel: no [B, H, M, N]
  // scores kept for backward), "plain" (the stock ops, the same math) or "auto" (fused at
  // every size where the kernel's AVX-512 softmax runs, else from 2^25 scores per attention:
  // model/fused_attention.h).
  std::string attention = "auto";
  std::string device = "cpu";  // with several processes "cuda" is cuda:LOCAL_RANK
  // How long the rendezvous and each collective wait for the other ranks (Gloo and NCCL).
  int dist_timeout_s = 600;

  template <class V>
  void Visit(V& v) {
    v.Field("epochs", epochs, "training epochs");
    v.Field("batch_size", batch_size, "pairs per step (per process)");
    v.Field("lr", lr, "maximum learning rate of the 1cycle policy");
    v.Field("detector_lr_scale", detector_lr_scale,
            "LR factor of trainable SuperPoint weights (their own AdamW group)");
    v.Field("seed", seed, "seed of every random choice");
    v.Field("pct_start", pct_start, "fraction of the steps spent raising the LR");
    v.Choice("schedule", schedule, {"step", "epoch"},
             "1cycle interval: every optimizer step, or once per epoch (as released)");
    v.Field("div_factor", div_factor, "initial LR = lr / div_factor");
    v.Field("final_div_factor", final_div_factor, "final LR = initial LR / final_div_factor");
    v.Choice("anneal", anneal, {"cos", "linear"}, "annealing shape");
    v.Field("cycle_momentum", cycle_momentum, "cycle AdamW beta1 inversely to the LR");
    v.Field("base_momentum", base_momentum, "beta1 at the LR peak");
    v.Field("max_momentum", max_momentum, "beta1 at the start and the end");
    v.Field("beta1", beta1, "AdamW beta1 without momentum cycling");
    v.Field("weight_decay", weight_decay, "AdamW decoupled weight decay");
    v.Field("beta2", beta2, "AdamW beta2");
    v.Field("eps", eps, "AdamW epsilon");
    v.Field("grad_clip", grad_clip, "max global gradient norm (0: off)");
    v.Field("samples_per_subset", samples_per_subset,
            "draws per scene per epoch (0: dataset rule)");
    v.Field("shuffle", shuffle, "shuffle each epoch (false: the pairs in order, each once)");
    v.Field("log_every", log_every, "steps between logged rows");
    v.Field("checkpoint_every", checkpoint_every, "epochs between kept checkpoints (0: off)");
    v.Field("val_pairs", val_pairs, "validation pairs per epoch (0: all)");
    v.Field("max_steps", max_steps, "stop after this many steps (0: no limit)");
    v.Field("workers", workers, "feature loading threads (0: the cores)");
    v.Field("prefetch", prefetch, "load the next batch while a step runs");
    v.Choice("precision", precision, {"fp32", "tf32", "bf16"},
             "fp32, tf32 (CUDA TF32 matmuls) or bf16 (autocast, fp32 master weights)");
    v.Field("recompute_layers", recompute_layers,
            "rerun each layer in backward instead of keeping its activations (less memory)");
    v.Choice("attention", attention, {"auto", "fused", "plain"},
             "CPU attention: the fused kernel (keeps no score matrix), the plain ops, or "
             "auto (fused for large score matrices)");
    v.Field("device", device, "cpu, cuda or cuda:N (several processes: cuda, one GPU each)");
    v.Field("dist_timeout_s", dist_timeout_s,
            "seconds the rendezvous and each collective wait for the other ranks");
  }
  void Check() const;
};

}  // namespace srpose
