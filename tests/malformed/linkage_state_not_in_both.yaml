name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
  - t0: 1
    tf: 2
    states:
      - {name: y}
    dynamics:
      y: "1"
linkage:
  - phases: [p1, p2]
    states: [x]
objective:
  minimize: "p2.final(y)"
