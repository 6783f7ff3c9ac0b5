name: m
model: {file: ../models/negative_max_force.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
