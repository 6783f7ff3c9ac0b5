name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, lower: -10, upper: 10}
    controls:
      - {name: u, lower: -10, upper: 10}
    dynamics: {x: u}
track:
  file: ../recordings/non_utf8.mot
  columns: {x: q1}
  cutoff: 2
objective:
  costs:
    - {name: fit, type: tracking}
