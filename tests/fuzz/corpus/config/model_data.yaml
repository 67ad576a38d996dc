model:
  n_layers: 2
  d_model: 64
data:
  name: mapfree
  mapfree:
    width: 540
