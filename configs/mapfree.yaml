# Fine-tuning on Niantic map-free from the ScanNet pretraining.
base: paper_base.yaml
init: runs/scannet/best.ckpt
data:
  name: mapfree
  root: data/mapfree
trainer:
  epochs: 200
  lr: 2.0e-5
