name: m
objective:
  minimize: "p1.final(x)"
