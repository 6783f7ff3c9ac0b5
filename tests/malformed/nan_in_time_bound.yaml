name: m
phases:
  - t0: 0
    tf: {lower: 0, upper: .NaN}
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
objective:
  minimize: "p1.tf"
