# CPU-scale base of the synthetic ablation study (configs/ablations/synthetic_study_*.yaml).
#
# Keypoint-level synthetic scene pairs (data.name synthetic_keypoints): every camera draws
# its own random intrinsics and image size, so intrinsic calibration matters; 128 keypoints
# per image, 2000 training pairs. The small model of ../synthetic_quick.yaml (2 layers, 64
# wide) with both CPU extensions (token_position, cross_init_logit 20). Batch 8, lr 1e-3,
# 4 epochs = 1000 steps: about 6 minutes per run on 2 shared cores. This recipe was
# reported to reach a validation median rotation error of about 3 degrees (the trivial
# pose scores ~15), but two runs of exactly this file (seeds 0 and 1) stayed at the
# trivial ~15 degrees (val AUC@20 ~1%), and so did one with 256 keypoints (15.7 degrees
# at step 750): check the full model learns before reading the ablations.
#
# `srpose eval` has no synthetic_keypoints loader, so scripts/sweep.py reads the test
# metrics of these runs from the validation row of the best epoch in metrics.csv.
base: ../synthetic_quick.yaml
model:
  task: scene
  n_layers: 2
  num_heads: 4
  d_model: 64
  token_position: true
  cross_init_logit: 20
data:
  name: synthetic_keypoints
  keypoints:
    num_keypoints: 128
    train_pairs: 2000
    val_pairs: 200
    test_pairs: 200
trainer:
  epochs: 4
  batch_size: 8
  lr: 1.0e-3
  log_every: 25
