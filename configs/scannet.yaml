# Pretraining on ScanNet from random init: 500 epochs of 200 pairs per scene, max LR 2e-4
# (docs/MODEL.md; the paper's main text says 1e-4). Every fine-tuning config starts from its
# best checkpoint.
base: paper_base.yaml
data:
  name: scannet
  root: data/scannet
trainer:
  epochs: 500
  lr: 2.0e-4
