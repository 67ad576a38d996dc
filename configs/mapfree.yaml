# Fine-tuning on Niantic map-free from the ScanNet pretraining. The frames (540x720,
# portrait) are detected at their own size, as released: its loader does not resize them
# (the paper says every image is resized to 640x480; docs/RECIPE.md).
base: paper_base.yaml
init: runs/scannet/best.ckpt
detector:
  resize: none
data:
  name: mapfree
  root: data/mapfree
trainer:
  epochs: 200
  lr: 2.0e-5
