name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
      - {name: v, initial: 0}
    dynamics:
      x: "v"
      v: "2*x + vv"
objective:
  minimize: "p1.final(x)"
