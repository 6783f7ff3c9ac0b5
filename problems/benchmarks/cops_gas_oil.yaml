name: cops_gas_oil
description: >-
  minimize sum_{j=1..21} [(y1(tau_j) - z1_j)^2 + (y2(tau_j) - z2_j)^2] over static parameters theta1..3
reference:
  objective: 0.0052366
  tolerance_rel: 2e-05
  source: >-
    COPS 3.0 problem 12 'Catalytic Cracking of Gas Oil' (5.2366e-3 for nh=100; MadNLP/COPSBenchmark.jl test/runtests.jl, data in ext/COPSBenchmarkJuMP/gasoil.jl); Tjoa & Biegler (1991); PSOPT Application Examples Sec. 4 (quotes COPS 5.23659e-3)
parameters:
  - {name: theta1, lower: 0.0, guess: 1.0}
  - {name: theta2, lower: 0.0, guess: 1.0}
  - {name: theta3, lower: 0.0, guess: 1.0}
data:
  obs:
    columns:
      tau: [0.0, 0.025, 0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.65, 0.75, 0.85, 0.95]
      z1: [1.0, 0.8105, 0.6208, 0.5258, 0.4345, 0.3903, 0.3342, 0.3034, 0.2735, 0.2405, 0.2283, 0.2071, 0.1669, 0.153, 0.1339, 0.1265, 0.12, 0.099, 0.087, 0.077, 0.069]
      z2: [0.0, 0.2, 0.2886, 0.301, 0.3215, 0.3123, 0.2716, 0.2551, 0.2258, 0.1959, 0.1789, 0.1457, 0.1198, 0.0909, 0.0719, 0.0561, 0.046, 0.028, 0.019, 0.014, 0.01]
phases:
  - t0: 0.0
    tf: 0.95
    states:
      - {name: y1, initial: 1.0}
      - {name: y2, initial: 0.0}
    dynamics:
      y1: "-(theta1 + theta3)*y1^2"
      y2: "theta1*y1^2 - theta2*y2"
objective:
  costs:
    - {name: fit, type: data_fit, phase: p1, data: obs, time: tau, states: {y1: z1, y2: z2}}
mesh:
  intervals: 20
  points: 8
solver:
  tolerance: 1.0e-9
