name: m
phases:
  - t0: 0
    tf: 1
    states:
      - {name: x, initial: 0}
      - {name: x0}
      - {name: x1}
      - {name: x2}
      - {name: x3}
      - {name: x4}
      - {name: x5}
      - {name: x6}
      - {name: x7}
      - {name: x8}
      - {name: x9}
      - {name: x10}
      - {name: x11}
      - {name: x12}
      - {name: x13}
      - {name: x14}
      - {name: x15}
      - {name: x16}
      - {name: x17}
      - {name: x18}
      - {name: x19}
      - {name: x20}
      - {name: x21}
      - {name: x22}
      - {name: x23}
      - {name: x24}
      - {name: x25}
      - {name: x26}
      - {name: x27}
      - {name: x28}
      - {name: x29}
      - {name: x30}
      - {name: x31}
      - {name: x32}
      - {name: x33}
      - {name: x34}
      - {name: x35}
      - {name: x36}
      - {name: x37}
      - {name: x38}
      - {name: x39}

    controls:
      - {name: u, lower: -1, upper: 1}
    dynamics:
      x: "u"
      x0: "u"
      x1: "u"
      x2: "u"
      x3: "u"
      x4: "u"
      x5: "u"
      x6: "u"
      x7: "u"
      x8: "u"
      x9: "u"
      x10: "u"
      x11: "u"
      x12: "u"
      x13: "u"
      x14: "u"
      x15: "u"
      x16: "u"
      x17: "u"
      x18: "u"
      x19: "u"
      x20: "u"
      x21: "u"
      x22: "u"
      x23: "u"
      x24: "u"
      x25: "u"
      x26: "u"
      x27: "u"
      x28: "u"
      x29: "u"
      x30: "u"
      x31: "u"
      x32: "u"
      x33: "u"
      x34: "u"
      x35: "u"
      x36: "u"
      x37: "u"
      x38: "u"
      x39: "u"
objective:
  minimize: "p1.final(x)"
mesh: {intervals: 100000, points: 30}
