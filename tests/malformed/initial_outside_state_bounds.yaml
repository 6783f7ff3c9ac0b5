name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, lower: 0, upper: 1, initial: 2}
    dynamics:
      x: "1"
objective:
  minimize: "p1.final(x)"
