# Detector variant: ScanNet pretraining with SIFT (OpenCV, 128-d descriptors), the start
# of matterport_sift.yaml and megadepth_sift.yaml.
base: ../scannet.yaml
detector:
  name: sift
  weights: ""
