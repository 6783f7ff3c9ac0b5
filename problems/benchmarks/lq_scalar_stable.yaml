name: lq_scalar_stable
description: >-
  minimize 0.5*integral(x^2+u^2), tf = 10
reference:
  objective: 1.67309397841219
  tolerance_rel: 1e-09
  source: >-
    Dymos docs/dymos_book/examples/hypersensitive/hypersensitive.ipynb (linear 'hyper-sensitive' variant, closed-form solution given in the notebook; asserted with tol 1e-2)
phases:
  - t0: 0.0
    tf: 10.0
    states:
      - {name: x, initial: 1.5, final: 1.0}
    controls:
      - {name: u}
    dynamics:
      x: "-x + u"
    integrals:
      - {name: J, integrand: "0.5*(x^2 + u^2)"}
objective:
  minimize: "J"
mesh:
  intervals: 10
  points: 6
solver:
  tolerance: 1.0e-10
