# Fine-tuning on Linemod (BOP lm, PBR training scenes; 1200 keypoints as released).
base: paper_base.yaml
init: runs/scannet/best.ckpt
model:
  task: object
detector:
  max_keypoints: 1200
data:
  name: linemod
  root: data/lm
trainer:
  epochs: 200
  lr: 2.0e-5
