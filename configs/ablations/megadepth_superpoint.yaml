# Detector variant: SuperPoint (the paper's detector; identical to megadepth_full.yaml, kept so
# that a detector sweep names both detectors).
base: megadepth_full.yaml
detector:
  name: superpoint
