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
  file: ../recordings/marker_misaligned.trc
  columns: {x: KNE_X}
  cutoff: 2
objective:
  costs:
    - {name: fit, type: tracking}
