# Learn a real human handwriting motion: the LASA "GShape" (7 demonstrations, positions in mm).
# The policy maps the phase s = t / t_end to the pen position (x, y); it is measured by
# leave-one-demonstration-out over all 7 demonstrations, since which one is held out matters.
name: handwriting
description: LASA GShape, GP policy over phase, leave-one-demonstration-out evaluation
seed: 0
demonstrations:
  type: lasa
  shapes: [GShape]
  demos: all              # all 7 demonstrations, 1000 samples each
inputs:
  - {name: phase, type: real}
outputs: [x, y]
resample: 100             # each training demonstration cut to 100 evenly spaced samples
policy:
  type: gp
  kernel: {type: matern, nu: 2.5, lengthscale: 0.2, variance: 1.0}
  noise: 0.01             # starting value of the noise variance (normalised outputs)
  optimize: true
  restarts: 2
evaluate:
  protocol: leave_one_out # tests on all 1000 samples of each held-out demonstration
  metrics: [rmse, r2, nlpd, coverage95]
