name: a
phases: x: y
