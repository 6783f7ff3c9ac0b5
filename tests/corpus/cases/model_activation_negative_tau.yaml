name: m
model: {file: ../models/activation_negative_tau.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
