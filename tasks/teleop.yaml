# Human-to-TIAGo motion transfer (thesis 5.4): a human motion drives TIAGo in PyBullet in real
# time (100 Hz) through the correspondence map (5.41-5.46), the whole-body controller, the
# role-adaptive admittance and the differential-drive base follower (docs/xsens.md).
#
# The robot runs from the motion itself (execute: type teleop), not from the learnt policy.
# No Xsens recording installs here: the motions are generated from a kinematic human model
# (plugins/lfdkit-xsens, docs/xsens.md); with a real recording use
# `demonstrations: {type: mvnx, paths: [...]}` and `motions: [{recording: /abs/path.mvnx}]`.
# The same motions are demonstrations a GP learns from: here the hand's spiral in the frontal
# plane over the phase and the body height (people of 1.60-1.90 m), left-one-out.
#
# Needs: pip install -e ./plugins/lfdkit-tiago ./plugins/lfdkit-xsens
name: teleop
description: a generated human spiral and walk drive TIAGo through the correspondence map; GP on the hand path
seed: 0
demonstrations:
  type: xsens_generated
  motions: [spiral]
  heights_m: [1.6, 1.7, 1.8, 1.9]
  duration_s: 6.0
  rate_hz: 30.0
  segments: [right_hand]
inputs:
  - {name: phase, type: real}
  - {name: height_m, type: real}       # attr of the generated demonstrations (m)
outputs: [right_hand_y, right_hand_z]  # m
resample: 60
policy:
  type: gp
  kernel:
    type: product
    kernels:
      - {type: matern, nu: 2.5, lengthscale: 0.1, active_dims: [phase]}
      - {type: se, lengthscale: 0.3, variance: 1.0, fixed: [variance], active_dims: [height_m]}
  noise: 0.0001
  restarts: 1
evaluate:
  protocol: leave_one_out
  metrics: [rmse, r2]
execute:
  type: teleop
  realtime: true
  motions:
    - {generate: spiral, duration_s: 12.0, push: {start_s: 2.0, duration_s: 1.5, force_n: [0.0, 20.0, 0.0]}}
    - {generate: walk, duration_s: 20.0}
