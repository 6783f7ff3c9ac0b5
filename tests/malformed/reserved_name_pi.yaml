name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    controls:
      - {name: pi}
    dynamics:
      x: "pi"
objective:
  minimize: "p1.final(x)"
