name: double_integrator_max_distance
description: >-
  maximize x(tf) with tf = 1, |u| <= 1, v(0)=v(tf)=0
reference:
  objective: 0.25
  tolerance_rel: 1e-06
  source: >-
    Dymos docs/dymos_book/examples/double_integrator/double_integrator.ipynb and dymos/examples/double_integrator/test/test_double_integrator.py (x(tf)=0.25, tol 1e-4)
phases:
  - t0: 0.0
    tf: 1.0
    states:
      - {name: x, initial: 0.0}
      - {name: v, initial: 0.0, final: 0.0}
    controls:
      - {name: u, lower: -1.0, upper: 1.0}
    dynamics:
      x: "v"
      v: "u"
objective:
  maximize: "p1.final(x)"
mesh:
  intervals: 10
  points: 4
solver:
  tolerance: 1.0e-9
