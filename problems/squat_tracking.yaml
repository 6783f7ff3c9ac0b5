# Tracking a recorded squat (data/squat_recordings/labval_video_squat.mot, OpenCap video
# kinematics, 1.45 s) with the planar 2-DOF, 5-muscle model: the thesis cost
#   J = w1 · ∫ Σ e² dt + w2 · ∫ Σ ((q_ref − q) / (π/2))² dt
# with the recording low-passed (zero-lag 2nd-order Butterworth, 10 Hz) and resampled by
# spline. The phase's t0 and tf come from the recording (`timing: true`). The recorded standing
# posture is not q = 0, so the initial and final states are free (at rest).
name: squat_tracking
description: >-
  Planar 2-DOF, 5-muscle model tracking a recorded squat (ankle and knee angles), least
  excitations plus normalised tracking error
model:
  file: ../models/squat2d.yaml
track:
  file: ../data/squat_recordings/labval_video_squat.mot   # inDegrees=no: radians
  columns:
    q1: q1             # or {column: ankle_angle_r, sign: 1, scale: 1, offset: 0, unit: deg}
    q2: q2
  cutoff: 10           # Hz (the default)
  timing: true         # t0, tf of the phase = the recording's window
guess:
  file: ../data/squat_recordings/labval_video_squat.mot   # q1, q2 from the recording
phases:
  - name: squat
    t0: {}
    tf: {}
    states:
      - {name: u1, initial: 0.0, final: 0.0}
      - {name: u2, initial: 0.0, final: 0.0}
objective:
  costs:
    - {name: effort, type: effort, weight: 1.0}                       # w1 · ∫ Σ e²
    - {name: tracking, type: tracking, weight: 1000.0, scale: pi/2}    # w2 · ∫ Σ ((q_ref − q)/(π/2))²
mesh:
  intervals: 30
  points: 3
  scheme: flipped_lgr
  refine: false
solver:
  tolerance: 1.0e-8
