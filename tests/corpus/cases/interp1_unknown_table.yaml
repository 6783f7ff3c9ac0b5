name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    controls:
      - {name: u, lower: -1, upper: 1}
    dynamics:
      x: "u + interp1(drag, cd, x)"
objective:
  minimize: "p1.final(x)"
