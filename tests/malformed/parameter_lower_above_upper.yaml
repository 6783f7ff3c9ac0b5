name: m
parameters:
  - {name: k, lower: 2, upper: 1}
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "k"
objective:
  minimize: "p1.final(x)"
