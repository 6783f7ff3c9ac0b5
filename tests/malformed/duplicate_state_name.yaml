name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
      - {name: x, initial: 1}
    dynamics:
      x: "1"
objective:
  minimize: "p1.final(x)"
