name: m
phases:
objective:
  minimize: "1"
