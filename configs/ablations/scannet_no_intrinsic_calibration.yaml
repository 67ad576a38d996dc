# Ablation: ScanNet pretraining without intrinsic calibration (pixels scaled to [-1, 1] by the image size instead of K^-1).
# The Matterport / MegaDepth fine-tuning of this variant starts from its best.ckpt.
base: ../scannet.yaml
model:
  intrinsic_calibration: false
