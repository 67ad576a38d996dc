# Detector variant on the synthetic renderer: SIFT (= ../synthetic_quick.yaml).
base: ../synthetic_quick.yaml
detector:
  name: sift
