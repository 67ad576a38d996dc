# Synthetic ablation study: without the prior-knowledge guidance (cross-attention scores not multiplied by descriptor similarity).
base: synthetic_study_base.yaml
model:
  guidance: false
