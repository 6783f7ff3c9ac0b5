name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
    dynamics:
      x: "1"
objective:
  costs:
    - name: effort
      type: expression
      expr: "p1.final(x)"
      wieght: 2
