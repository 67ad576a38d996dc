# The main job (scripts/quickstart.sh), stage 3 of 3: a small SRPose fine-tuned on the
# built-in synthetic renderer, from the keypoint-level stages 1 (clean pairs,
# configs/synthetic_quick_pretrain.yaml) and 2 (RootSIFT-like ambiguous pairs,
# configs/synthetic_quick_sift_like.yaml); 6 min of the quickstart's ~22 on a 2-core CPU.
#
# Scene task with different random intrinsics and image sizes per camera; SIFT (OpenCV,
# no weights needed) with 256 keypoints per image, detected once per run and kept in
# memory; a 2-layer, 64-wide model; relative rotations up to 30 degrees.
#
# Two extensions beyond the paper (README "Training"): the input tokens also carry
# Linear(2, d) of the calibrated keypoint, and the cross attention starts sharpened on
# descriptor matches. Without them this model stayed at the trivial pose (median
# rotation error ~15 degrees) for 1000+ steps.
model:
  n_layers: 2
  num_heads: 4
  d_model: 64
  token_position: true
  cross_init_logit: 20
detector:
  name: sift
  max_keypoints: 256
  # Unit-norm descriptors, as the keypoint-level stages have: the stage-1 model scored a
  # median rotation error of 29 deg on these pairs with raw OpenCV SIFT (norm ~512), 14
  # with RootSIFT.
  root_sift: true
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
  epochs: 8
  batch_size: 8
  lr: 1.0e-3
  pct_start: 0.2
  grad_clip: 1.0
  log_every: 25
  workers: 2
cache_dir: cache/features
