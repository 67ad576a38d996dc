# Ablation: the full model on matterport (the paper's configuration, SuperPoint), unchanged.
base: ../matterport.yaml
