# The LASA benchmark (../lasa-benchmark.yaml) on the 6 shapes of benchmarks/lasa_comparison.py, the shapes of
# the reference figures of issue 15; otherwise the same task. (positions in mm)
# Every policy maps the phase s = t / t_end to the pen position (x, y). Leave one demonstration out
# *within each shape*: each of the 42 folds learns from the other 6 demonstrations of the held-out
# one's shape only, and is scored on all 1000 samples of the held-out demonstration.
#   lfdkit compare tasks/lasa-benchmark/six-shapes.yaml --policy gp --policy gp_het=tasks/lasa-benchmark/gp_het.yaml \
#     --policy promp --policy dmp --policy gmr --policy kmp --jobs 2
# (docs/benchmarks.md has the measured table.)
name: lasa-benchmark-6
description: LASA, 6 shapes (GShape JShape NShape Sshape WShape Angle), leave-one-demonstration-out within each shape, GP and the thesis' baselines
seed: 0
demonstrations:
  type: lasa
  shapes: [GShape, JShape, NShape, Sshape, WShape, Angle]
  demos: all
inputs:
  - {name: phase, type: real}
outputs: [x, y]
resample: 100             # each training demonstration cut to 100 evenly spaced samples
policy:
  type: gp
  kernel: {type: matern, nu: 2.5, lengthscale: 0.2, variance: 1.0}
  noise: 0.01
  optimize: true
  restarts: 2
evaluate:
  protocol: leave_one_out
  options: {within: shape}  # each fold learns from the held-out demonstration's shape only
  metrics: [rmse, nlpd, coverage95]
