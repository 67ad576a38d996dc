# Detector variant on the synthetic renderer: SuperPoint (convert the weights once, see
# ../paper_base.yaml). Same small model and data as ../synthetic_quick.yaml.
base: ../synthetic_quick.yaml
detector:
  name: superpoint
  threshold: 0.0
  weights: checkpoints/superpoint.ckpt
