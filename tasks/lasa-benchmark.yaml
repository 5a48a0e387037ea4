# The LASA handwriting benchmark: all 30 shapes, 7 real human demonstrations each (positions in mm).
# Every policy maps the phase s = t / t_end to the pen position (x, y). Leave one demonstration out
# *within each shape*: each of the 210 folds learns from the other 6 demonstrations of the held-out
# one's shape only, and is scored on all 1000 samples of the held-out demonstration.
#   lfdkit compare tasks/lasa-benchmark.yaml --policy gp --policy gp_het=tasks/lasa-benchmark/gp_het.yaml \
#     --policy promp --policy dmp --policy gmr --policy kmp --jobs 2
# (docs/benchmarks.md has the measured table.)
name: lasa-benchmark
description: LASA, 30 shapes, leave-one-demonstration-out within each shape, GP and the thesis' baselines
seed: 0
demonstrations:
  type: lasa
  shapes: [Angle, BendedLine, CShape, DoubleBendedLine, GShape, JShape, JShape_2, Khamesh, LShape,
           Leaf_1, Leaf_2, Line, Multi_Models_1, Multi_Models_2, Multi_Models_3, Multi_Models_4,
           NShape, PShape, RShape, Saeghe, Sharpc, Sine, Snake, Spoon, Sshape, Trapezoid, WShape,
           Worm, Zshape, heee]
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
