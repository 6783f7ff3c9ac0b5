name: two_burn_orbit_raise
description: >-
  minimize total delta-v (state deltav at end of burn2), canonical units (DU = Earth radius, mu = 1)
reference:
  objective: 0.3995
  tolerance_rel: 0.002
  source: >-
    Dymos docs/dymos_book/examples/finite_burn_orbit_raise/finite_burn_orbit_raise.ipynb and dymos/examples/finite_burn_orbit_raise/test/test_ex_two_burn_orbit_raise.py (deltav = 0.3995, tol 2e-3); after Enright & Conway (1991)
constants:
  c: 1.5
phases:
  - name: burn1
    t0: 0.0
    tf: {lower: 0.5, upper: 10.0, guess: 1.5}
    duration: {lower: 0.5, upper: 10.0}
    states:
      - {name: r, initial: 1.0, guess: [1.0, 1.3]}
      - {name: theta, initial: 0.0, guess: [0.0, 0.5]}
      - {name: vr, initial: 0.0, guess: [0.0, 0.2]}
      - {name: vt, initial: 1.0, guess: [1.0, 0.95]}
      - {name: accel, initial: 0.1, guess: [0.1, 0.12]}
      - {name: deltav, initial: 0.0, guess: [0.0, 0.15]}
    controls:
      - {name: u1, lower: -0.5235987755982988, upper: 0.5235987755982988}
    dynamics:
      r: "vr"
      theta: "vt/r"
      vr: "vt^2/r - 1/r^2 + accel*sin(u1)"
      vt: "-vr*vt/r + accel*cos(u1)"
      accel: "accel^2/c"
      deltav: "accel"
  - name: coast
    t0: {lower: 0.5, upper: 20.0, guess: 1.5}
    tf: {guess: 4.0}
    duration: {lower: 0.5, upper: 50.0}
    states:
      - {name: r, guess: [1.3, 2.9]}
      - {name: theta, guess: [0.5, 2.5]}
      - {name: vr, guess: [0.2, 0.05]}
      - {name: vt, guess: [0.95, 0.55]}
      - {name: accel, initial: 0.0, final: 0.0, guess: 0.0}
      - {name: deltav, guess: 0.15}
    controls:
      - {name: u1, lower: 0.0, upper: 0.0}
    dynamics:
      r: "vr"
      theta: "vt/r"
      vr: "vt^2/r - 1/r^2 + accel*sin(u1)"
      vt: "-vr*vt/r + accel*cos(u1)"
      accel: "accel^2/c"
      deltav: "accel"
  - name: burn2
    t0: {lower: 0.5, upper: 50.0, guess: 4.0}
    tf: {guess: 4.5}
    duration: {lower: 0.5, upper: 10.0}
    states:
      - {name: r, final: 3.0, guess: [2.9, 3.0]}
      - {name: theta, guess: [2.5, 2.8]}
      - {name: vr, final: 0.0, guess: [0.05, 0.0]}
      - {name: vt, final: 0.5773502691896257, guess: [0.55, 0.577]}
      - {name: accel, guess: [0.12, 0.13]}
      - {name: deltav, guess: [0.15, 0.4]}
    controls:
      - {name: u1, lower: -1.5707963267948966, upper: 1.5707963267948966}
    dynamics:
      r: "vr"
      theta: "vt/r"
      vr: "vt^2/r - 1/r^2 + accel*sin(u1)"
      vt: "-vr*vt/r + accel*cos(u1)"
      accel: "accel^2/c"
      deltav: "accel"
linkage:
  - {phases: [burn1, coast], states: [r, theta, vr, vt, deltav]}
  - {phases: [coast, burn2], states: [r, theta, vr, vt, deltav]}
  - {phases: [burn1, burn2], states: [accel], time: false}
objective:
  minimize: "p3.final(deltav)"
mesh:
  intervals: 10
  points: 4
solver:
  tolerance: 1.0e-9
