# Ablation: matterport fine-tuning without the prior-knowledge guidance (cross-attention scores not multiplied by descriptor similarity),
# from the ScanNet pretraining of the same variant (scannet_no_guidance.yaml).
base: ../matterport.yaml
init: runs/ablations/scannet_no_guidance/best.ckpt
model:
  guidance: false
