# Which door to demonstrate next? (active learning from demonstration, thesis ch. 10)
#
# The synthetic door teacher demonstrates two doors (radii 0.45 and 0.85 m, two demonstrations
# each); the policy learns the hand pose over the phase AND the door radius (a real task
# variable), so it can open doors of other radii. `lfdkit suggest` ranks the radii a next
# demonstration could be given at by how much it would reduce the policy's predictive variance
# over the doors of interest:
#
#   lfdkit suggest tasks/door-active.yaml --variable radius --candidates 0.35,0.45,0.55,0.65,0.75,0.85,0.95
#
# benchmarks/active_learning.py measures the suggestions against random choices (docs/active-learning.md).
name: door-active
description: door opening over phase and radius, from two radii; which radius to demonstrate next
seed: 0
demonstrations:
  type: synthetic_door
  radii: [0.45, 0.85]
  demos_per_radius: 2
  target_angle_deg: 80
  samples: 200
inputs:
  - {name: phase, type: real}
  - {name: radius, type: real}
outputs: [x, z, theta]
resample: 40
policy:
  type: gp
  kernel:
    type: product
    kernels:
      # bounds keep L-BFGS-B out of the white-noise corner (lengthscales at 1e-5, seen on this
      # data with 5 demonstrations: log marginal likelihood -257 against -107 inside the bounds)
      - {type: se, lengthscale: 0.2, active_dims: [phase], bounds: {lengthscale: [0.05, 5.0]}}
      - {type: se, lengthscale: 0.3, active_dims: [radius], bounds: {lengthscale: [0.1, 10.0]}}
  noise: 0.001
  restarts: 2
evaluate:
  protocol: none
