data:
  ho3d:
    held_out: [BB14, SM2]
  augmentation: {}
