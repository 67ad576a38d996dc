# The paper's architecture and recipe (docs/MODEL.md "Loss and training recipe"): 6 layers,
# 4 heads, width 256, SuperPoint with 1024 keypoints in training (2048 in evaluation:
# --set detector.max_keypoints=2048), images stretched to 640x480, batch 32, AdamW and
# 1cycle with pct_start 0.3.
#
# SuperPoint weights cannot be downloaded here: convert them once with
#   /usr/bin/python3 scripts/convert_superpoint.py superpoint_v1.pth checkpoints/superpoint.ckpt
# or take them from a released SRPose checkpoint converted by
#   /usr/bin/python3 scripts/convert_official_checkpoint.py released.ckpt checkpoints/released.ckpt
#
# A step of batch 32 keeps ~28 GiB of activations for backward; on a smaller device add
# --set trainer.recompute_layers=true (6.1 GiB, one more forward per step: docs/PERFORMANCE.md).
model:
  n_layers: 6
  num_heads: 4
  d_model: 256
detector:
  name: superpoint
  max_keypoints: 1024
  threshold: 0.0
  resize: 640x480
  weights: checkpoints/superpoint.ckpt
trainer:
  batch_size: 32
  pct_start: 0.3
  # The released OneCycleLR steps once per epoch (E points over the run), not per step.
  schedule: epoch
  div_factor: 25
  final_div_factor: 10000
