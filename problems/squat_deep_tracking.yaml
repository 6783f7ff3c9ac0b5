# A squat tracked with a full-body OpenSim model: OpenCap's LaiUhlrich2022 (scaled), made
# sagittal, the right foot welded to the floor (`root: calcn_r`, as Moco's squatToStand model
# is built) and both legs lumped as in squat2d (the left leg follows the right one; the right
# leg's 40 muscles at twice their force). It tracks the right hip, knee and ankle of the same
# recorded squat that problems/squat_tracking.yaml tracks with squat2d (the second of five
# squats in OpenCap's squats1_videoAndMocap.mot, 1.63-3.08 s, knee to 80 degrees).
# The trunk and arms are locked (the model drives them by ideal torque actuators, which are
# not read), and so are the joints that leave the sagittal plane.
name: squat_deep_tracking
description: >-
  LaiUhlrich2022 made sagittal with the foot on the floor, both legs lumped, tracking the right
  hip, knee and ankle of a recorded squat; least excitations plus normalised tracking error
model:
  file: ../models/osim/LaiUhlrich2022_scaled.osim
  root: calcn_r
  sagittal: true
  lock: {lumbar_extension: 0.0, arm_flex_r: 0.0, arm_flex_l: 0.0, elbow_flex_r: 0.0, elbow_flex_l: 0.0}
  follow: {hip_flexion_l: hip_flexion_r, knee_angle_l: knee_angle_r, ankle_angle_l: ankle_angle_r}
  muscles: ["*_r"]
  max_isometric_force_scale: 2.0    # both legs' muscles
track:
  file: ../data/squat_recordings/raw/squats1_videoAndMocap.mot   # degrees (inDegrees=yes)
  columns:
    hip_flexion_r: hip_flexion_r
    knee_angle_r: knee_angle_r
    ankle_angle_r: ankle_angle_r
  window: [1.63, 3.08]
  shift: -1.63
  cutoff: 10
  timing: true
guess:
  file: ../data/squat_recordings/raw/squats1_videoAndMocap.mot
phases:
  - name: squat
    t0: {}
    tf: {}
    states:
      - {name: u_hip_flexion_r, initial: 0.0, final: 0.0}
      - {name: u_knee_angle_r, initial: 0.0, final: 0.0}
      - {name: u_ankle_angle_r, initial: 0.0, final: 0.0}
objective:
  costs:
    - {name: effort, type: effort, weight: 1.0}
    - {name: tracking, type: tracking, weight: 1000.0, scale: pi/2}
mesh:
  intervals: 30
  points: 3
  scheme: flipped_lgr
  refine: false
solver:
  tolerance: 1.0e-6
