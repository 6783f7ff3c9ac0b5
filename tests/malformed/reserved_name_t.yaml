name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: t, initial: 0}
    dynamics:
      t: "1"
objective:
  minimize: "p1.final(t)"
