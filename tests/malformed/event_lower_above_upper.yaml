name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
events:
  - expr: "p1.final(x)"
    lower: 3
    upper: 2
objective:
  minimize: "p1.final(x)"
