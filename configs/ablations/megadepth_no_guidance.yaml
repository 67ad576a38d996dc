# Ablation: megadepth fine-tuning without the prior-knowledge guidance (cross-attention scores not multiplied by descriptor similarity),
# from the ScanNet pretraining of the same variant (scannet_no_guidance.yaml).
base: ../megadepth.yaml
init: runs/ablations/scannet_no_guidance/best.ckpt
model:
  guidance: false
