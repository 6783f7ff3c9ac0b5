# A short abduction for the shoulder OCP tests: 20° → 50° in 0.6 s and back, coarse frames.
name: shoulder_ocp_test_task
shoulder_inverse:
  model: ../../models/shoulder_das3.yaml
  motion: {plane_deg: 0, from_deg: 20, to_deg: 50, raise_s: 0.6}
  step_s: 0.05
