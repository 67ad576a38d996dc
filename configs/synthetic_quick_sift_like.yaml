# The main job (scripts/quickstart.sh), stage 2 of 3: keypoint-level pairs whose
# descriptors have the statistics RootSIFT has on the renderer's images, fine-tuned from
# stage 1 (synthetic_quick_pretrain.yaml) so that the model learns to read pose through
# ambiguous matches before it meets real detections (stage 3, synthetic_quick.yaml).
#
# Measured on 20 rendered validation pairs (SIFT, 256 keypoints, RootSIFT; docs/RESULTS.md):
# 42% of keypoints have a true match within 3 px, mean prior S = (cos + 1) / 2 = 0.83,
# S of the true match 0.94, best other S in its row 0.95, true match the row maximum for
# 58%. The settings below give 0.82 / 0.94 / 0.94 / 0.47 in a numpy model of this
# generator (20 pairs; 16 prototypes for repeated texture, a shared component for
# RootSIFT's non-negative mean, 20% outliers, 300 points for partial overlap); stage 1's
# clean pairs give 0.50 / 0.995 / 0.62 / 1.0.
#
# 3000 steps (12 epochs): at 1000 this stage ended at 8.9 deg median rotation error on its
# own pairs and the quickstart's test AUC@20 was 2.7%; at 3000, 4.2 deg and 7.3%
# (docs/RESULTS.md). 3000 steps of stage 3 instead gave 4.5%.
base: synthetic_quick_pretrain.yaml
data:
  keypoints:
    num_keypoints: 256
    num_points: 300
    outlier_fraction: 0.2
    descriptor_noise: 0.7
    descriptor_clusters: 16
    cluster_spread: 0.55
    descriptor_offset: 1.3
trainer:
  epochs: 12
