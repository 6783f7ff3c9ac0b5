name: m
model: {file: ../models/coordinate_lower_above_upper.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
