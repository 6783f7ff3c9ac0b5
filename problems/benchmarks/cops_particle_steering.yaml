name: cops_particle_steering
description: >-
  minimize tf (linear tangent steering)
reference:
  objective: 0.5545709
  tolerance_rel: 2e-06
  source: >-
    COPS 3.0 (Dolan, More, Munson 2004) problem 9 'Particle Steering' (5.54577e-1 for nh=200, as in MadNLP/COPSBenchmark.jl test/runtests.jl; model ext/COPSBenchmarkJuMP/steering.jl); PSOPT examples/lts 'linear tangent steering' objective 5.545709e-01 (doc/SQP_ALL_EXAMPLES.csv)
constants:
  a: 100.0
phases:
  - t0: 0.0
    tf: {lower: 0.0, guess: 0.5}
    states:
      - {name: x1, initial: 0.0}
      - {name: x2, initial: 0.0, final: 5.0}
      - {name: x3, initial: 0.0, final: 45.0}
      - {name: x4, initial: 0.0, final: 0.0}
    controls:
      - {name: u, lower: -1.5707963267948966, upper: 1.5707963267948966}
    dynamics:
      x1: "x3"
      x2: "x4"
      x3: "a*cos(u)"
      x4: "a*sin(u)"
objective:
  minimize: "p1.tf"
mesh:
  intervals: 10
  points: 6
solver:
  tolerance: 1.0e-9
