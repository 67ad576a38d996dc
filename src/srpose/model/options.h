// Options of the SRPose regressor (config section `model`).
#pragma once

#include <string>

#include "srpose/core/config.h"

namespace srpose {

struct ModelOptions {
  int n_layers = 6;
  int num_heads = 4;
  int d_model = 256;
  // Width D_in of the detector's descriptors; 0 = take it from the detector.
  int descriptor_dim = 0;
  std::string task = "scene";
  // Ablations of the paper (all on = the released model).
  bool guidance = true;
  bool cross_attention = true;
  bool position_encoding = true;
  bool intrinsic_calibration = true;
  // Extension (not in the paper, off in every released model): also add Linear(2, d) of
  // the calibrated keypoint to each input token. The paper's tokens carry position only
  // through the self-attention scores, which takes long training to exploit; explicit
  // coordinates let a small model learn geometry within minutes on a CPU.
  bool token_position = false;
  // Extension, initialisation only (checkpoints unaffected): cross attention starts with
  // every score raised by this much before the guidance multiplies it by S, so attention
  // begins concentrated on descriptor matches instead of uniform. A small model sat at the
  // trivial pose for 1000 steps without it; with 20 and token_position it reached 2.9
  // degrees median rotation error in 1000 steps (docs/RESULTS.md; either alone did not).
  double cross_init_logit = 0;
  // Object task, batches of several pairs: the box prompt pads each pair's view 0 to the
  // batch's largest in-box count with copies of keypoint 0. The released code lets those
  // copies take part in attention (a pair's pose then depends on its batch mates) and
  // leaves them out of the pooling only; off, srpose masks them in attention too, so a
  // pair gets the pose it would get alone. Identical for one pair. On: the released
  // training exactly (tests/cli/train_parity_test.cc).
  bool released_box_padding = false;
  // Inference precision of the regressor (infer, eval, the API; training has
  // trainer.precision): fp32, tf32 (CUDA) or bf16 (autocast, core/precision.h). How a model
  // is run, not what it is: checkpoints do not record it.
  std::string precision = "fp32";

  template <class V>
  void Visit(V& v) {
    v.Field("n_layers", n_layers, "number of self + cross layers");
    v.Field("num_heads", num_heads, "attention heads");
    v.Field("d_model", d_model, "model width d");
    v.Field("descriptor_dim", descriptor_dim, "detector descriptor width (0: from detector)");
    v.Choice("task", task, {"scene", "object"}, "scene or object (box prompt) task");
    v.Field("guidance", guidance, "multiply cross-attention scores by descriptor similarity");
    v.Field("cross_attention", cross_attention, "off: each cross block becomes a self block");
    v.Field("position_encoding", position_encoding, "add the keypoint position encoding");
    v.Field("intrinsic_calibration", intrinsic_calibration,
            "K^-1 keypoints (off: pixels scaled to [-1, 1] by the image size)");
    v.Field("token_position", token_position,
            "extension: add Linear(2, d) of the calibrated keypoint to the input tokens");
    v.Field("cross_init_logit", cross_init_logit,
            "extension: cross-attention scores start raised by this (0: default init)");
    v.Field("released_box_padding", released_box_padding,
            "object batches: the box prompt's padding attends, as released (off: masked)");
    v.Choice("precision", precision, {"fp32", "tf32", "bf16"},
             "inference precision of the regressor (training: trainer.precision)");
  }
  void Check() const;
  bool object_task() const { return task == "object"; }
  int head_dim() const { return d_model / num_heads; }
};

}  // namespace srpose
