# extends the sibling
base: [base.yaml]
model:
  task: object
  guidance: false
data:
  colmap: {min_overlap: 0.2, max_overlap: 0.8}
