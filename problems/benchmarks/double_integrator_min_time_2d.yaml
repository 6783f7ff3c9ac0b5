name: double_integrator_min_time_2d
description: >-
  minimize tf (rest-to-rest planar double integrator, each acceleration component |u_i| <= 1)
reference:
  objective: 20.0
  tolerance_rel: 1e-06
  source: >-
    Dymos dymos/examples/flying_robot/test/test_flying_robot.py (t_f = 20.0, tol 1e-3; GaussLobatto 8 segments order 5 / Radau / Birkhoff 30 nodes)
phases:
  - t0: 0.0
    tf: {lower: 0.1, upper: 10000.0, guess: 25.0}
    states:
      - {name: x1, initial: 0.0, final: -100.0}
      - {name: x2, initial: 0.0, final: 100.0}
      - {name: v1, initial: 0.0, final: 0.0}
      - {name: v2, initial: 0.0, final: 0.0}
    controls:
      - {name: u1, lower: -1.0, upper: 1.0}
      - {name: u2, lower: -1.0, upper: 1.0}
    dynamics:
      x1: "v1"
      x2: "v2"
      v1: "u1"
      v2: "u2"
objective:
  minimize: "p1.tf"
mesh:
  intervals: 10
  points: 4
solver:
  tolerance: 1.0e-9
