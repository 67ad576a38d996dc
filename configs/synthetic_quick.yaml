# The main job (scripts/quickstart.sh): a small SRPose that learns something useful on the
# built-in synthetic renderer in a few minutes on a 2-core CPU.
#
# Scene task with different random intrinsics and image sizes per camera; SIFT (OpenCV,
# no weights needed) with 256 keypoints per image, detected once and cached; a 2-layer,
# 64-wide model; relative rotations up to 30 degrees as an easy first curriculum stage.
model:
  n_layers: 2
  num_heads: 4
  d_model: 64
detector:
  name: sift
  max_keypoints: 256
  resize: 640x480
data:
  name: synthetic
  synthetic:
    task: scene
    train_pairs: 1000
    val_pairs: 100
    test_pairs: 100
    max_rotation_deg: 30
    max_translation_m: 1.0
trainer:
  epochs: 40
  batch_size: 16
  lr: 1.0e-3
  pct_start: 0.2
  grad_clip: 1.0
  log_every: 10
  workers: 2
cache_dir: cache/features
