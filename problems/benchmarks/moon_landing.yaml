name: moon_landing
description: >-
  maximize final mass m(tf) (soft landing, free tf), normalized lunar gravity = 1
reference:
  objective: 0.3953
  tolerance_rel: 0.0005
  source: >-
    Dymos docs/dymos_book/examples/moon_landing/moon_landing.ipynb; dymos/examples/moon_landing/test/test_moon_landing_problem.py (m_f = 0.3953, tol 1e-3 and 1e-4; Birkhoff 20 nodes); problem from Meditch (1964)
constants:
  Tmax: 1.227
  ce: 2.349
phases:
  - t0: 0.0
    tf: {lower: 0.0, guess: 1.5}
    states:
      - {name: h, initial: 1.0, final: 0.0}
      - {name: v, initial: -0.783, final: 0.0}
      - {name: m, lower: 0.001, initial: 1.0}
    controls:
      - {name: T, lower: 0.0, upper: 1.227}
    dynamics:
      h: "v"
      v: "-1 + T/m"
      m: "-T/ce"
objective:
  maximize: "p1.final(m)"
mesh:
  intervals: 30
  points: 3
solver:
  tolerance: 1.0e-9
