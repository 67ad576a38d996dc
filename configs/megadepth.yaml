# Fine-tuning on MegaDepth from the ScanNet pretraining (translation in SfM units).
base: paper_base.yaml
init: runs/scannet/best.ckpt
data:
  name: megadepth
  root: data/megadepth
trainer:
  epochs: 500
  lr: 2.0e-5
