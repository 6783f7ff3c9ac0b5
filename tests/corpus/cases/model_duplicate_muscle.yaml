name: m
model: {file: ../models/duplicate_muscle.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
