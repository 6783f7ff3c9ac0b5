name: m
phases:
  - t0: 0
    tf: {lower: 0, upper: 5}
    duration: {lower: -5, upper: -1}
    states:
      - {name: x, initial: 0}
    controls:
      - {name: u, lower: -1, upper: 1}
    dynamics:
      x: "u"
objective:
  minimize: "p1.final(x)"
