# Ablation: megadepth fine-tuning without intrinsic calibration (pixels scaled to [-1, 1] by the image size instead of K^-1),
# from the ScanNet pretraining of the same variant (scannet_no_intrinsic_calibration.yaml).
base: ../megadepth.yaml
init: runs/ablations/scannet_no_intrinsic_calibration/best.ckpt
model:
  intrinsic_calibration: false
