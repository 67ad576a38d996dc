# Detector variant on the synthetic renderer: DISK (kornia 0.7.1 / LightGlue, 128-d descriptors).
# Same small model and data as ../synthetic_quick.yaml. Weights: see scannet_disk.yaml.
base: ../synthetic_quick.yaml
detector:
  name: disk
  threshold: 0.0
  weights: checkpoints/disk_depth.ckpt
