name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    aux:
      a: "b + 1"
      b: "2*a"
    dynamics:
      x: "a"
objective:
  minimize: "p1.final(x)"
