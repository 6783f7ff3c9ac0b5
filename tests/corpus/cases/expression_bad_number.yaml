name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    controls:
      - {name: u, lower: -1, upper: 1}
    dynamics:
      x: "1.2.3 * u"
objective:
  minimize: "p1.final(x)"
