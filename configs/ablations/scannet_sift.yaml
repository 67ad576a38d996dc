# Detector variant: ScanNet pretraining with SIFT (OpenCV, 128-d descriptors), the start
# of matterport_sift.yaml and megadepth_sift.yaml.
base: ../scannet.yaml
detector:
  name: sift
  # Unit-norm RootSIFT: raw OpenCV SIFT has norm ~512 (docs/RESULTS.md, rendered pairs).
  root_sift: true
  weights: ""
