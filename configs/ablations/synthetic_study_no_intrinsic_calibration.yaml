# Synthetic ablation study: without intrinsic calibration (pixels scaled to [-1, 1] by the image size instead of K^-1).
base: synthetic_study_base.yaml
model:
  intrinsic_calibration: false
