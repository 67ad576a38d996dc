# CPU-scale base of the synthetic ablation study (configs/ablations/synthetic_study_*.yaml).
#
# The quickstart's stage 1 (../synthetic_quick_pretrain.yaml): keypoint-level synthetic
# scene pairs (data.name synthetic_keypoints) where every camera draws its own random
# intrinsics and image size, so intrinsic calibration matters; 128 keypoints per image,
# every keypoint a point seen by both cameras, little descriptor noise; the small model
# (2 layers, 64 wide) with both CPU extensions (token_position, cross_init_logit 20);
# rotation-weighted loss; batch 8, lr 1e-3, 4 epochs = 1000 steps (~5 minutes per run on
# 2 quiet cores). The full model reaches a validation median rotation error of 2.9
# degrees with seed 0 (the trivial pose scores ~15). With the harder defaults of
# data.keypoints (400 points, 20% outliers, descriptor noise 0.3) and all loss terms at 1
# it stayed at the trivial ~15 degrees for 1000 steps in three runs.
#
# `srpose eval` has no synthetic_keypoints loader, so scripts/sweep.py reads the test
# metrics of these runs from the validation row of the best epoch in metrics.csv.
base: ../synthetic_quick_pretrain.yaml
data:
  keypoints:
    val_pairs: 200
    test_pairs: 200
