name: m
model: {file: ../models/one_path_point.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
