name: brachistochrone_free_y
description: >-
  minimize tf to reach the vertical line x=1 (y downward, y(tf) free)
reference:
  objective: 0.312480130708665
  tolerance_rel: 1e-08
  source: >-
    YAPSS (stevenrhall/yapss) src/yapss/examples/brachistochrone.py and tests/examples/test_brachistochrone.py (J = 0.312480130708665, rel tol 1e-8 over LG/LGR/LGL)
constants:
  g: 32.174
phases:
  - t0: 0.0
    tf: {lower: 0.0, guess: 0.5}
    states:
      - {name: x, lower: 0, initial: 0, final: 1}
      - {name: y, lower: 0, initial: 0}
      - {name: v, lower: 0, initial: 0}
    controls:
      - {name: u, lower: 0, upper: 1.5707963267948966}
    dynamics:
      x: "v*cos(u)"
      y: "v*sin(u)"
      v: "g*sin(u)"
objective:
  minimize: "p1.tf"
mesh:
  intervals: 10
  points: 8
solver:
  tolerance: 1.0e-10
