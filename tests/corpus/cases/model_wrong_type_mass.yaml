name: m
model: {file: ../models/wrong_type_mass.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
