# Detector variant: SIFT (OpenCV, 128-d descriptors) with the paper's keypoint budget,
# fine-tuned from a ScanNet pretraining with the same detector (scannet_sift.yaml): the
# SuperPoint-pretrained weights expect 256-d descriptors.
base: ../matterport.yaml
init: runs/ablations/scannet_sift/best.ckpt
detector:
  name: sift
  # Unit-norm RootSIFT: raw OpenCV SIFT has norm ~512 (docs/RESULTS.md, rendered pairs).
  root_sift: true
  weights: ""
