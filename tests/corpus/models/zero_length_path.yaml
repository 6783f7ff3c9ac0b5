# A muscle whose origin and insertion coincide at every posture.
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
activation: {tau_a: 0.015, tau_d: 0.060, b: 0.1}
muscles:
  - name: M
    max_isometric_force: 100
    optimal_fiber_length: 0.1
    tendon_slack_length: 0.2
    pennation_angle: 0.0
    max_contraction_velocity: 1.0
    path:
      - {body: ground, point: [0.0, 0.0]}
      - {body: link, point: [0.0, 0.0]}
