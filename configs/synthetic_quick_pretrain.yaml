# The main job (scripts/quickstart.sh), stage 1 of 3: the same small model pretrained on
# keypoint-level synthetic pairs (no rendering, no detector: ~5x faster per pair) of
# SIFT's descriptor width, made easy (every keypoint a point seen by both cameras, little
# descriptor noise). The rotation term is weighted up and the translation angles left out
# so that the model first learns to read rotation from the matches (median rotation error
# 15 -> 2.9 degrees in 1000 steps in our run); stage 2 (synthetic_quick_sift_like.yaml) makes the
# matches ambiguous like RootSIFT's, stage 3 (synthetic_quick.yaml) fine-tunes on rendered
# images with every loss term.
base: synthetic_quick.yaml
data:
  name: synthetic_keypoints
  keypoints:
    num_keypoints: 128
    descriptor_dim: 128
    num_points: 140
    outlier_fraction: 0
    descriptor_noise: 0.1
    train_pairs: 2000
    val_pairs: 100
    test_pairs: 100
trainer:
  epochs: 4
  batch_size: 8
  lr: 1.0e-3
  log_every: 50
loss:
  rotation_angle: 10
  translation_angle: 0
  translation_direction: 0
