# Detector variant: ALIKED (LightGlue's aliked-n16, 128-d descriptors) with the paper's
# keypoint budget, fine-tuned from a ScanNet pretraining with the same detector
# (scannet_aliked.yaml), as the SIFT variant: the SuperPoint-pretrained weights expect 256-d
# descriptors. Weights: see scannet_aliked.yaml.
base: ../matterport.yaml
init: runs/ablations/scannet_aliked/best.ckpt
detector:
  name: aliked
  aliked_model: aliked-n16
  threshold: 0.0
  weights: checkpoints/aliked_n16.ckpt
