# The squat of squat.yaml under a composite criterion (the squat thesis's question: which cost
# predicts the motion): muscle effort plus, at a weight to sweep, the knee's joint load. The
# terms' other candidates are listed with weight 0 so that a sweep can turn any of them on:
#   ocp sweep problems/squat_criteria.yaml --set objective.costs.knee_load.weight=0,0.01,0.1 \
#       -o results/squat-criteria
# or trade effort against metabolic energy (README "What the model computes is usable too"):
#   ocp sweep problems/squat_criteria.yaml --set objective.costs.knee_load.weight=0 \
#       --set objective.costs.energy.weight=0,1e-4,1e-3 -o results/squat-energy
# (every term reads the model's outputs; README "What the model computes is usable too").
name: squat_criteria
description: >-
  Planar squat to (30°, 60°) and back in 1 s: Σe² plus weighted knee reaction, fatigue,
  stress, smoothness (acceleration, jerk) and metabolic energy terms (weights to sweep)
model:
  file: ../models/squat2d.yaml
phases:
  - name: down
    t0: 0.0
    tf: 0.5
    states:
      - {name: q1, initial: 0.0, final: 0.5235987755982988}
      - {name: q2, initial: 0.0, final: 1.0471975511965976}
      - {name: u1, initial: 0.0, final: 0.0}
      - {name: u2, initial: 0.0, final: 0.0}
  - name: up
    t0: 0.5
    tf: 1.0
    states:
      - {name: q1, final: 0.0}
      - {name: q2, final: 0.0}
      - {name: u1, final: 0.0}
      - {name: u2, final: 0.0}
linkage:
  - {phases: [down, up], time: false}
objective:
  costs:
    - {name: effort, type: effort}
    # ∫ (|R_knee| / body weight)² dt
    - {name: knee_load, type: joint_reaction, joints: [knee], weight: 0.01}
    - {name: fatigue, type: activation, exponent: 3, weight: 0}
    - {name: stress, type: stress, weight: 0}
    - {name: smoothness, type: acceleration, weight: 0}
    # ∫ Σ (du̇/dt)² dt, the minimum-jerk criterion
    - {name: jerk, type: jerk, weight: 0}
    # ∫ Ė dt (J), Bhargava et al. (2004) as OpenSim's smoothed model (Moco's)
    - {name: energy, type: metabolic, model: bhargava2004, weight: 0}
mesh: {intervals: 20, points: 3, scheme: flipped_lgr, refine: false}
solver: {tolerance: 1.0e-8}
