# Ablation on the synthetic renderer (../synthetic_quick.yaml: SIFT, small model): without intrinsic calibration (pixels scaled to [-1, 1] by the image size instead of K^-1).
base: ../synthetic_quick.yaml
model:
  intrinsic_calibration: false
