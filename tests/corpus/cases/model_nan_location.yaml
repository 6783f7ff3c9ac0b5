name: m
model: {file: ../models/nan_location.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
