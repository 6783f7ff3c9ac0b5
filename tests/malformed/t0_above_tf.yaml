name: m
phases:
  - t0: 5
    tf: {lower: 0, upper: 2}
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
objective:
  minimize: "p1.tf"
