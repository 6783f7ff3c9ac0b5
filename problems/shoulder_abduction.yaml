# The shoulder abduction as an optimal control problem (issue 11): the DAS3 arm raised in the
# frontal plane from 20° towards 150° in 2 s and lowered again in 2 s (the slow abduction of
# shoulder_abduction_slow.yaml), two phases, tracking the task's prescribed motion (rhythm +
# input-angle correction) with the least squared excitations:
#   J = ∫ Σ e² dt + ∫ Σ a² dt + 10 ∫ Σ r² dt + 100 ∫ Σ ((q_ref − q)/0.1 rad)² dt
# States: the 11 coordinates, their speeds u_<q> and the 138 activations a_<element>;
# controls: the excitations e_<element>, the accelerations udot_<q> (implicit dynamics), the
# closed chain's forces F_TS, F_AI ≥ 0 (scapula pressed onto the thorax) and F_conoid ≥ 0
# (tension), reserve actuators r_<q> (±10 N·m at ±1) and the GH joint force GH_n, GH_ap,
# GH_si (N, glenoid axes). At every collocation point
# M(q)u̇ + h(q, u) = τ_passive + W(q)λ + Σ Q_i(q, u, a_i) + 10 r, the chain holds
# (TS and AI on the thorax ellipsoid, the conoid at its length), the GH force is the one the
# motion and the muscles give, inside the glenoid stability cone (model.gh_stability,
# default on): path constraints.
# The initial guess is the IFDO path of the same task (its inverse dynamics and load
# sharing); `guess: {method: linear}` starts from the bounds' midpoints instead.
name: shoulder_abduction
description: >-
  DAS3 shoulder (11 DOF, 138 elements, closed scapulothoracic chain): frontal-plane abduction
  20° → 150° → 20° in 2 s + 2 s, tracking the rhythm-based motion with least squared
  excitations, from the IFDO path
model:
  file: ../models/shoulder_das3_overhead.yaml
  reserve: 10               # N·m of a reserve control at ±1
  passive_muscle_forces: false
track:
  file: shoulder_abduction_slow.yaml   # a shoulder inverse task: its corrected motion
  filter: false                        # already low-passed at 3 Hz by the task
  columns:
    SC_y: SC_y
    SC_z: SC_z
    SC_x: SC_x
    AC_y: AC_y
    AC_z: AC_z
    AC_x: AC_x
    GH_y: GH_y
    GH_z: GH_z
    GH_yy: GH_yy
    EL_x: EL_x
    PS_y: PS_y
guess:
  file: shoulder_abduction_slow.yaml   # its IFDO path: q, u, u̇, a, e, chain forces, reserves
phases:
  - name: raise
    t0: 0.0
    tf: 2.0
    states:
      - {name: u_SC_y, initial: 0.0}
      - {name: u_SC_z, initial: 0.0}
      - {name: u_SC_x, initial: 0.0}
      - {name: u_AC_y, initial: 0.0}
      - {name: u_AC_z, initial: 0.0}
      - {name: u_AC_x, initial: 0.0}
      - {name: u_GH_y, initial: 0.0}
      - {name: u_GH_z, initial: 0.0}
      - {name: u_GH_yy, initial: 0.0}
      - {name: u_EL_x, initial: 0.0}
      - {name: u_PS_y, initial: 0.0}
  - name: lower
    t0: 2.0
    tf: 4.0
    states:
      - {name: u_SC_y, final: 0.0}
      - {name: u_SC_z, final: 0.0}
      - {name: u_SC_x, final: 0.0}
      - {name: u_AC_y, final: 0.0}
      - {name: u_AC_z, final: 0.0}
      - {name: u_AC_x, final: 0.0}
      - {name: u_GH_y, final: 0.0}
      - {name: u_GH_z, final: 0.0}
      - {name: u_GH_yy, final: 0.0}
      - {name: u_EL_x, final: 0.0}
      - {name: u_PS_y, final: 0.0}
linkage:
  - {phases: [raise, lower], time: false}
objective:
  costs:
    - {name: effort, type: effort, controls: [e_*]}
    - {name: activations, type: effort, states: [a_*]}   # no free co-contraction at t = 0
    - {name: reserves, type: effort, controls: [r_*], weight: 10}
    - {name: tracking, type: tracking, weight: 100, scale: 0.1}
mesh:
  intervals: 8
  points: 3
  scheme: flipped_lgr
  # intervals clustered at each phase's ends (tanh, β = 2): the raise starts from rest with
  # the accelerations the task asks for at once, and on the uniform 8 × 3 mesh the accuracy
  # check found its first interval 25 % off (the speeds u_SC_z, u_GH_z; session 23); on this
  # one the worst interval is 4.0 % off (lowering, 3.0-3.48 s), within the check's 5 %
  spacing: {clustered: 2.0}
  refine: false
  # the accuracy check (5 %, default) re-integrates every interval with Radau IIA: about 10 s
  # here (over 15 min in session 18, 2 min in session 23)
solver:
  tolerance: 1.0e-6
  max_iterations: 1000
  # the IFDO guess is close: started at Ipopt's default barrier (0.1) the solve on the
  # rescaled fibre lengths wandered (184 iterations, 32 in restoration, 176 s); from 1e-3 it
  # takes 40 iterations (35 s) to the same optimum (J 12.12526137, session 22)
  mu_init: 1.0e-3
