name: m
model: {file: ../models/nan_tendon_slack.yaml}
phases:
  - t0: 0
    tf: 1
objective:
  costs:
    - {name: effort, type: effort}
