# Detector variant: ScanNet pretraining with DISK (kornia 0.7.1 / LightGlue, 128-d descriptors),
# the start of matterport_disk.yaml and megadepth_disk.yaml. Convert the weights once:
#   /usr/bin/python3 scripts/convert_disk.py depth-save.pth checkpoints/disk_depth.ckpt
base: ../scannet.yaml
detector:
  name: disk
  threshold: 0.0
  weights: checkpoints/disk_depth.ckpt
