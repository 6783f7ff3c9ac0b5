name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: 2x, initial: 0}
    dynamics:
      2x: "1"
objective:
  minimize: "p1.final(x)"
