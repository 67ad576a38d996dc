# Detector variant: ScanNet pretraining with ALIKED (LightGlue's aliked-n16, 128-d descriptors),
# the start of matterport_aliked.yaml and megadepth_aliked.yaml. Convert the weights once:
#   /usr/bin/python3 scripts/convert_aliked.py aliked-n16.pth checkpoints/aliked_n16.ckpt
base: ../scannet.yaml
detector:
  name: aliked
  aliked_model: aliked-n16
  threshold: 0.0
  weights: checkpoints/aliked_n16.ckpt
