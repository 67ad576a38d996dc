# Ablation: the full model on megadepth (the paper's configuration, SuperPoint), unchanged.
base: ../megadepth.yaml
