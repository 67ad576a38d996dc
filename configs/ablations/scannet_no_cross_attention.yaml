# Ablation: ScanNet pretraining with every cross-attention block replaced by a self-attention block.
# The Matterport / MegaDepth fine-tuning of this variant starts from its best.ckpt.
base: ../scannet.yaml
model:
  cross_attention: false
