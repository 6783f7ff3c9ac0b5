name: m
phases:
  - t0: 0
    tf: {lower: 1, uper: 2}
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
objective:
  minimize: "p1.final(x)"
