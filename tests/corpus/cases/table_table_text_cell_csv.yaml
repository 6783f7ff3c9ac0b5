name: m
data:
  ref: {file: ../recordings/table_text_cell.csv}
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "interp1(ref, y, t)"
objective:
  minimize: "p1.final(x)"
