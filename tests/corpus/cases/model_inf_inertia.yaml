name: m
model: {file: ../models/inf_inertia.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
