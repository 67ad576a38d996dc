# Ablation on the synthetic renderer (../synthetic_quick.yaml: SIFT, small model): without the keypoint position encoding.
base: ../synthetic_quick.yaml
model:
  position_encoding: false
