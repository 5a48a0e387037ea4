# tasks/door.yaml with the leader stiffness scheduled from the policy's predictive variance
# (docs/tiago.md, "Variance-scheduled stiffness"; benchmarks/stiffness.py runs it against constant).
# Learning to open doors (thesis 6.6.1): a teacher opens doors of three radii, twice each;
# the demonstrations are aligned by DTW on the task completion index and a heteroscedastic GP
# over the phase learns the hand pose (x, z, theta) relative to the grasp on the closed door.
# A fourth door (radius 0.65 m) is held out: while it is opened, the motion observed so far is
# fed back as via-points and the rest of the motion is predicted (online adaptation).
name: door-stiffness
description: door opening as tasks/door.yaml, admittance stiffness scheduled from the policy's variance
seed: 0
demonstrations:
  type: synthetic_door
  radii: [0.45, 0.65, 0.85, 0.55]   # the last one is held out (evaluate.holdout)
  demos_per_radius: 2
  target_angle_deg: 80
  samples: 200
inputs:
  - {name: phase, type: real}
outputs: [x, z, theta]
align:
  type: dtw
  distance: tci
  reference: median_duration
  n_samples: 200
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.2, variance: 1.0}
  noise: 0.001
  restarts: 2
  uncertainty:
    type: heteroscedastic
    correlation: {type: se, lengthscale: 0.1}
evaluate:
  protocol: online_adaptation
  holdout: {radius: [0.55]}
  options: {step: 5, via_variance: 1.0e-6}
execute:
  type: pybullet_tiago            # lfdkit-tiago plugin: TIAGo in PyBullet, admittance + whole-body QP
  door_radii: [0.55, 0.75]        # doors not among the learnt radii (0.55 is the held-out one)
  hinge_damping: 3.0
  via_points: true                # adapt online: observed hand poses (forward kinematics) -> via-points
  via_variance: 1.0e-3            # their variance: the hand is compliant, so it deviates by cm from the set-point
  stiffness:                      # stiff where the demonstrations agree, compliant where they differ
    mode: variance
    k_min: 200                    # N/m at the largest var_x + var_z along the phase
    k_max: 600                    # N/m at the smallest (= the admittance's constant k_max)
    k_min_rot: 20                 # N m/rad at the largest var_theta
    k_max_rot: 60
    rate: 40                      # N/(m s): rises limited so that (5.40) holds with the rate added
    rate_rot: 4
