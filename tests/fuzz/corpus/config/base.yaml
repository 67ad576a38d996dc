base: base.yaml
model: {num_heads: 2}
