name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
    path:
      - {expr: "x^2", lower: 1, upper: 0}
objective:
  minimize: "p1.final(x)"
