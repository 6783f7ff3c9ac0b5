name: m
model: {file: ../models/zero_fiber_length.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
