# Ablation on the synthetic renderer (../synthetic_quick.yaml: SIFT, small model): with every cross-attention block replaced by a self-attention block.
base: ../synthetic_quick.yaml
model:
  cross_attention: false
