name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: pos, initial: 0}
    controls:
      - {name: u}
    dynamics:
      pos: "1"
      u: "0"
objective:
  minimize: "p1.final(pos)"
