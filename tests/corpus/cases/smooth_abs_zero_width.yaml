name: m
phases:
  - t0: 0
    tf: {lower: 0, upper: 5}
    states:
      - {name: x, initial: 0}
    controls:
      - {name: u, lower: -1, upper: 1}
    dynamics:
      x: "u"
    integrals:
      - {name: J, integrand: "smooth_abs(u, 0)"}
objective:
  minimize: "p1.J"
