# Synthetic ablation study: the full model (every paper component on).
base: synthetic_study_base.yaml
