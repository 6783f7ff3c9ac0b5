# OpenSim Moco's squat-to-stand as Moco itself poses it (docs/peers/moco_squat_to_stand.md):
# squatToStand_3dof9musc.osim with the muscles of problems/squat_to_stand.yaml, and, as Moco's
# ModelProcessor and problem make it, no activation dynamics (ModOpIgnoreActivationDynamics:
# the excitations are the activations, no a_ states) and every control in [0.01, 1] (Millard's
# minimum activation, section 2.8 of the notes), and the muscle paths wrapped as OpenSim wraps
# them (`wrapping: opensim`: its tangent points and the moment arms of its point forces, which
# are not the slopes of its lengths: 2 % on the gluteus maximus at the deep squat). Moco's
# optimum: J = 0.30244937 on 25 Hermite–Simpson intervals. Here (25 LGR intervals × 3 points):
# J = 0.302298 in 28 Ipopt iterations (−5.0e-4 relative), 100 intervals J = 0.302418. With the
# exact wraps (`wrapping: exact`, the default) the optimum is J = 0.303325, 2.9e-3 above Moco's.
name: squat_to_stand_moco
description: >-
  Moco's squat-to-stand on squatToStand_3dof9musc.osim as Moco poses it: no activation
  dynamics (a = e), every excitation in [0.01, 1]; deep squat to standing in 1 s, minimum Σ e²
model:
  file: ../models/osim/squatToStand_3dof9musc.osim
  max_isometric_force_scale: 2.0
  passive_muscle_forces: false
  active_force_width_scale: 1.5
  activation_dynamics: false
  wrapping: opensim
phases:
  - name: stand
    t0: 0.0
    tf: 1.0
    states:
      - {name: hip_flexion_r, lower: -2.0, upper: 0.5, initial: -2.0, final: 0.0}
      - {name: knee_angle_r, lower: -2.0, upper: 0.0, initial: -2.0, final: 0.0}
      - {name: ankle_angle_r, lower: -0.75, upper: 0.75, initial: -0.5, final: 0.0}
      - {name: u_hip_flexion_r, initial: 0.0, final: 0.0}
      - {name: u_knee_angle_r, initial: 0.0, final: 0.0}
      - {name: u_ankle_angle_r, initial: 0.0, final: 0.0}
    controls:
      - {name: e_bifemsh_r, lower: 0.01, upper: 1.0}
      - {name: e_med_gas_r, lower: 0.01, upper: 1.0}
      - {name: e_glut_max2_r, lower: 0.01, upper: 1.0}
      - {name: e_psoas_r, lower: 0.01, upper: 1.0}
      - {name: e_rect_fem_r, lower: 0.01, upper: 1.0}
      - {name: e_semimem_r, lower: 0.01, upper: 1.0}
      - {name: e_soleus_r, lower: 0.01, upper: 1.0}
      - {name: e_tib_ant_r, lower: 0.01, upper: 1.0}
      - {name: e_vas_int_r, lower: 0.01, upper: 1.0}
objective:
  costs:
    - {name: effort, type: effort}
mesh:
  intervals: 25
  points: 3
  # LGR as in the README's comparison with Moco (the default is flipped_lgr since issue 21)
  scheme: lgr
  refine: false
solver:
  tolerance: 1.0e-6
