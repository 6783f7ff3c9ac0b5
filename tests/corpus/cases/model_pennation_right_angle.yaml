name: m
model: {file: ../models/pennation_right_angle.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
