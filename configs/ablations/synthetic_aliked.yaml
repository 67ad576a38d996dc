# Detector variant on the synthetic renderer: ALIKED (LightGlue's aliked-n16, 128-d descriptors).
# Same small model and data as ../synthetic_quick.yaml. Weights: see scannet_aliked.yaml.
base: ../synthetic_quick.yaml
detector:
  name: aliked
  aliked_model: aliked-n16
  threshold: 0.0
  weights: checkpoints/aliked_n16.ckpt
