# Fine-tuning on HO3D v3 (object task: a box prompt in view 0; GL camera axes kept).
base: paper_base.yaml
init: runs/scannet/best.ckpt
model:
  task: object
data:
  name: ho3d
  root: data/ho3d
trainer:
  epochs: 200
  lr: 2.0e-5
