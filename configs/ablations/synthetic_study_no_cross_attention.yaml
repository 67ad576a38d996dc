# Synthetic ablation study: with every cross-attention block replaced by a self-attention block.
base: synthetic_study_base.yaml
model:
  cross_attention: false
