# Ablation on the synthetic renderer (../synthetic_quick.yaml: SIFT, small model): without the prior-knowledge guidance (cross-attention scores not multiplied by descriptor similarity).
base: ../synthetic_quick.yaml
model:
  guidance: false
