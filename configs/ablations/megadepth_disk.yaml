# Detector variant: DISK (kornia 0.7.1 / LightGlue, 128-d descriptors) with the paper's
# keypoint budget, fine-tuned from a ScanNet pretraining with the same detector
# (scannet_disk.yaml), as the SIFT variant: the SuperPoint-pretrained weights expect 256-d
# descriptors. Weights: see scannet_disk.yaml.
base: ../megadepth.yaml
init: runs/ablations/scannet_disk/best.ckpt
detector:
  name: disk
  threshold: 0.0
  weights: checkpoints/disk_depth.ckpt
