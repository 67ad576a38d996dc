# Ablation: megadepth fine-tuning without the keypoint position encoding,
# from the ScanNet pretraining of the same variant (scannet_no_position_encoding.yaml).
base: ../megadepth.yaml
init: runs/ablations/scannet_no_position_encoding/best.ckpt
model:
  position_encoding: false
