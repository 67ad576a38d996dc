# Ablation: the full model, ScanNet pretraining (same as ../scannet.yaml).
base: ../scannet.yaml
