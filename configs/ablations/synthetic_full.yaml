# Ablation on the synthetic renderer: the full model (= ../synthetic_quick.yaml).
base: ../synthetic_quick.yaml
