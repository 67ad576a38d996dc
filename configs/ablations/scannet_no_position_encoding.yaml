# Ablation: ScanNet pretraining without the keypoint position encoding.
# The Matterport / MegaDepth fine-tuning of this variant starts from its best.ckpt.
base: ../scannet.yaml
model:
  position_encoding: false
