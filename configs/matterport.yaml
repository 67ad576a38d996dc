# Fine-tuning on Matterport (SparsePlanes split) from the ScanNet pretraining.
base: paper_base.yaml
init: runs/scannet/best.ckpt
data:
  name: matterport
  root: data/mp3d
trainer:
  epochs: 200
  lr: 5.0e-5
