# Detector variant: SuperPoint (the paper's detector; identical to matterport_full.yaml, kept so
# that a detector sweep names both detectors).
base: matterport_full.yaml
detector:
  name: superpoint
