# Pretraining on ScanNet from random init: 500 epochs of 200 pairs per scene, max LR 1e-4
# as released (configs/scannet.yaml of frickyinn/SRPose) and in the paper's main text (its
# hyper-parameter table says 2e-4; docs/RECIPE.md). Every fine-tuning config starts from its
# best checkpoint.
base: paper_base.yaml
data:
  name: scannet
  root: data/scannet
trainer:
  epochs: 500
  lr: 1.0e-4
