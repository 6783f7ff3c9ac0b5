name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
      - {name: speed, initial: 0}
    dynamics:
      x: "speed"
      speed: "1"
events:
  - expr: "p1.final(sped) - 1"
    equals: 0
objective:
  minimize: "p1.final(x)"
