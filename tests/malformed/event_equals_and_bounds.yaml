name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
events:
  - {expr: "p1.final(x)", equals: 1, lower: 0}
objective:
  minimize: "p1.final(x)"
