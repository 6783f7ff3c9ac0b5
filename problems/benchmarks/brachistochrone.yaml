name: brachistochrone
description: >-
  minimize final time tf (y measured downward, theta measured from the vertical)
reference:
  objective: 0.824759143156625
  tolerance_rel: 1e-07
  source: >-
    PSOPT Application Examples Document (V. Becerra), Sec. 2 'Brachistochrone', Table 1; code PSOPT/psopt examples/brac1/brac1.cxx; after Bryson & Ho (1975)
constants:
  g: 9.8
phases:
  - t0: 0.0
    tf: {lower: 0.0, upper: 10.0, guess: 1.0}
    states:
      - {name: x, lower: 0, upper: 20, initial: 0, final: 2}
      - {name: y, lower: 0, upper: 20, initial: 0, final: 2}
      - {name: v, lower: 0, upper: 20, initial: 0}
    controls:
      - {name: theta, lower: 0, upper: 6.283185307179586, guess: 1.0}
    dynamics:
      x: "v*sin(theta)"
      y: "v*cos(theta)"
      v: "g*cos(theta)"
objective:
  minimize: "p1.tf"
mesh:
  intervals: 10
  points: 6
solver:
  tolerance: 1.0e-10
