name: hyper_sensitive
description: >-
  minimize 0.5*integral(x^2+u^2), tf = 10000
reference:
  objective: 3.362056904943
  tolerance_rel: 1e-06
  source: >-
    Patterson & Rao (2014) GPOPS-II, ACM TOMS 41(1), Example 1 (hyper-sensitive); Rao & Mease (2000); Betts (2020, 3rd ed.) Example 10.7 as quoted in csu-hmc/opty examples-gallery/beginner/plot_betts_10_7.py ('as per the book it is 6.7241' for the un-halved cost)
phases:
  - t0: 0.0
    tf: 10000.0
    states:
      - {name: x, initial: 1.0, final: 1.5}
    controls:
      - {name: u}
    dynamics:
      x: "-x^3 + u"
    integrals:
      - {name: J, integrand: "0.5*(x^2 + u^2)"}
objective:
  minimize: "J"
mesh:
  intervals: 60
  points: 4
  spacing: {clustered: 7.0}
solver:
  tolerance: 1.0e-9
