# Ablation: megadepth fine-tuning with every cross-attention block replaced by a self-attention block,
# from the ScanNet pretraining of the same variant (scannet_no_cross_attention.yaml).
base: ../megadepth.yaml
init: runs/ablations/scannet_no_cross_attention/best.ckpt
model:
  cross_attention: false
