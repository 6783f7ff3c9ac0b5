name: m
phases:
  - name: a
    t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
  - name: b
    t0: 1
    tf: 2
    states:
      - {name: x}
    dynamics:
      x: "1"
linkage:
  - {phases: [a, c]}
objective:
  minimize: "b.final(x)"
