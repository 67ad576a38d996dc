# Ablation: ScanNet pretraining without the prior-knowledge guidance (cross-attention scores not multiplied by descriptor similarity).
# The Matterport / MegaDepth fine-tuning of this variant starts from its best.ckpt.
base: ../scannet.yaml
model:
  guidance: false
