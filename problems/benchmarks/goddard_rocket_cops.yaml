name: goddard_rocket_cops
description: >-
  maximize h(tf), tf free (nondimensional Goddard rocket)
reference:
  objective: 1.01283
  tolerance_rel: 2e-05
  source: >-
    Dolan, More & Munson, 'Benchmarking Optimization Software with COPS 3.0', ANL/MCS-TM-273 (2004), problem 10 'Goddard Rocket'; value 1.01283 for nh=400 as used in MadNLP/COPSBenchmark.jl test/runtests.jl ('value reported in cops3.pdf', rtol 1e-4); model ext/COPSBenchmarkJuMP/rocket.jl
constants:
  h0: 1.0
  v0: 0.0
  m0: 1.0
  g0: 1.0
  Tc: 3.5
  hc: 500.0
  vc: 620.0
  mc: 0.6
  c: 0.5
  Dc: 310.0
  Tmax: 3.5
  mf: 0.6
phases:
  - t0: 0.0
    tf: {lower: 0.0, guess: 0.2}
    states:
      - {name: h, lower: 1.0, initial: 1.0}
      - {name: v, lower: 0.0, initial: 0.0}
      - {name: m, lower: 0.6, upper: 1.0, initial: 1.0, final: 0.6}
    controls:
      - {name: T, lower: 0.0, upper: 3.5}
    aux:
      D: "Dc*v^2*exp(-hc*(h-h0)/h0)"
      g: "g0*(h0/h)^2"
    dynamics:
      h: "v"
      v: "(T - Dc*v^2*exp(-hc*(h - h0)/h0) - m*g0*(h0/h)^2)/m"
      m: "-T/c"
objective:
  maximize: "p1.final(h)"
mesh:
  intervals: 100
  points: 3
solver:
  tolerance: 1.0e-9
