# a billion-laughs alias expansion
a: &a [1,1,1,1,1,1,1,1,1,1]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g,*g]
name: pendulum
gravity: [0.0, -9.81]
coordinates:
  - {name: q1, speed: u1, lower: -1.0, upper: 1.0}
bodies:
  - name: link
    parent: ground
    joint: {coordinate: q1, axis: 1}
    location: [0.0, 0.0]
    mass: 1.0
    com: [0.0, 0.5]
    inertia: 0.1
muscles:
  - name: M
    max_isometric_force: 100
    optimal_fiber_length: 0.1
    tendon_slack_length: 0.2
    pennation_angle: 0.0
    max_contraction_velocity: 1.0
    path:
      - {body: ground, point: [0.1, 0.1]}
      - {body: link, point: [0.0, 0.3]}
