name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    controls:
      - {name: u, lower: -1, upper: 1}
    dynamics:
      x: "u"
objective:
  costs:
    - {name: fit, type: tracking}
track:
  file: ../recordings/no_such_recording.mot
  columns: {x: q1}
