# Planar 2-DOF, 5-muscle squat model (../shared/models/squat.md, reproduced from its tables).
# World axes: x forward, y up; origin at the ground-reaction point T, so the ankle A is at
# (-LB, HB) = (-0.15, 0.08). Angles are counter-clockwise; q1 tilts the shank forward
# (clockwise, hence axis -1) and q2 flexes the knee (the thigh turns back by q2).
# Bodies: shank (frame origin at A, y along A->K), thigh (origin at K, y along K->H),
# and the HAT point mass welded at the hip H. The foot is welded to the floor (no dynamics).
# Muscles: straight lines from origin (segment COM) to an insertion offset from the joint
# (squat.md §5 default geometry r = 0.05, 0.04, 0.03, 0.05, 0.05 m).
name: squat2d
description: Planar lower-limb squat model, 2 DOF, 5 De Groote 2016 muscles (squat.md)
gravity: [0.0, -9.81]
coordinates:
  - {name: q1, speed: u1, lower: -0.5, upper: 1.5, speed_lower: -20, speed_upper: 20}
  - {name: q2, speed: u2, lower: 0.0, upper: 2.5, speed_lower: -20, speed_upper: 20}
bodies:
  - name: shank
    parent: ground
    joint: {coordinate: q1, axis: -1}
    joint_name: ankle
    location: [-0.15, 0.08]
    mass: 7.5
    com: [0.0, 0.2]
    inertia: 0.065
  - name: thigh
    parent: shank
    joint: {coordinate: q2, axis: 1}
    joint_name: knee
    location: [0.0, 0.435]
    mass: 15.15
    com: [0.0, 0.2]
    inertia: 0.126
  - name: hat
    parent: thigh
    joint_name: hip
    location: [0.0, 0.4]
    mass: 51.22
activation: {tau_a: 0.015, tau_d: 0.060, b: 0.1}
muscles:
  - name: SOL
    max_isometric_force: 18000
    optimal_fiber_length: 0.1287
    tendon_slack_length: 0.1118
    pennation_angle: 0.4939
    max_contraction_velocity: 1.2865
    path:
      - {body: shank, point: [0.0, 0.2]}
      - {body: ground, point: [-0.2, 0.08]}
  - name: TA
    max_isometric_force: 3000
    optimal_fiber_length: 0.1400
    tendon_slack_length: 0.0866
    pennation_angle: 0.1676
    max_contraction_velocity: 1.4004
    path:
      - {body: shank, point: [0.0, 0.2]}
      - {body: ground, point: [-0.11, 0.08]}
  - name: BFSH
    max_isometric_force: 8700
    optimal_fiber_length: 0.1699
    tendon_slack_length: 0.0701
    pennation_angle: 0.2025
    max_contraction_velocity: 1.6993
    path:
      - {body: thigh, point: [0.0, 0.2]}
      - {body: shank, point: [-0.03, 0.435]}
  - name: VAS
    passive_fiber_force: sometimes
    max_isometric_force: 18900
    optimal_fiber_length: 0.1890
    tendon_slack_length: 0.1197
    pennation_angle: 0.5166
    max_contraction_velocity: 1.8899
    path:
      - {body: thigh, point: [0.0, 0.2]}
      - {body: shank, point: [0.05, 0.435]}
  - name: GAS
    max_isometric_force: 7700
    optimal_fiber_length: 0.3536
    tendon_slack_length: 0.2840
    pennation_angle: 0.1728
    max_contraction_velocity: 3.5364
    path:
      - {body: thigh, point: [0.0, 0.2]}
      - {body: ground, point: [-0.2, 0.08]}
