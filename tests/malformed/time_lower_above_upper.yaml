name: m
phases:
  - t0: 0
    tf: {lower: 5, upper: 2}
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
objective:
  minimize: "p1.tf"
