# Synthetic ablation study: without the keypoint position encoding.
base: synthetic_study_base.yaml
model:
  position_encoding: false
