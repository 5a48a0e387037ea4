# Learning to write (thesis 6.6.2, Tables 6.1 and 6.2): one GP policy for several letters and sizes.
#
# Inputs (design-matrix columns in this order; kernels pick theirs by name with active_dims,
# and compound_symmetry takes its levels from the categorical input):
#   0  phase  rho   real         (t - t0) / (t_end - t0) in [0, 1]
#   1  size   iota  integer      height = size x 8 mm, sizes 2..6
#   2  letter kappa categorical  C, G, N, S (LASA letter shapes standing in for the thesis' A-D)
# Outputs: pen position x, y (mm).
#
# Data: the `letters` interface, 4 letters x 5 sizes x 5 demonstrations = 100 demonstrations.
# The sizes are made by scaling each LASA demonstration uniformly about its end point (the
# origin) to a height of size x 8 mm (lfdkit/data/letters.py); replicate k of a letter is LASA
# demonstration k at every size.
#
# Alignment: as in the thesis ("the dataset, after aligning temporally the trajectories"), every
# demonstration is warped by DTW on its task completion index (the fraction of its path length
# travelled, which does not depend on the letter or the size) onto the demonstration of median
# duration, 200 phases each. The alignment is fitted on the training demonstrations of each split
# only (its reference is in report.json, details.folds.*.reference); test demonstrations take no
# part in it and are scored at their own phase (evaluate.test_alignment: own_phase, the default).
#
# Evaluation: 50/50 random split (10 test demonstrations per size), R2 on every recorded sample
# of the test demonstrations (per output too: x, y in mm), for {product, sum, ANOVA} x
# {SE, Matern 5/2} on the phase (Table 6.2);
# k_Z is the cosine kernel (6.68) on the sizes warped to [0, 1] and k_K compound symmetry (6.69).
# The task's own policy is ANOVA + Matern 5/2; the variants are the other five designs, and
# ANOVA with a learnt weight per interaction order (order_variances, additive GPs), which can
# reach the product as a limit.
# Named splits refit the task's policy and every variant: interpolation (train sizes 3, 5; test
# size 4) and extrapolation (train sizes 5, 6; test size 4), thesis figure 6.34 b-c.
# Measured (seed 0) in docs/kernels.md. 25 fits with 4 restarts each (the final policy, then 8 designs
# x 3 splits): 4 min 46 s on an idle 2-core machine (2026-12-18; 30 min when 8 sessions shared it)
# (one thread is the default: torch's 2 threads were ~80x slower under contention).
name: letters
description: learning to write, letters x sizes, product / sum / ANOVA kernels (thesis 6.6.2)
seed: 0
demonstrations:
  type: letters
  letters: [C, G, N, S]
  sizes: [2, 3, 4, 5, 6]
  demos: [0, 1, 2, 3, 4]
inputs:
  - {name: phase, type: real}
  - {name: size, type: integer}
  - {name: letter, type: categorical, levels: [C, G, N, S]}
outputs: [x, y]
align:
  type: dtw
  distance: tci
  reference: median_duration
  n_samples: 200
resample: 25              # 25 samples of each training demonstration (as thesis 6.6.2): N = 25 x demos
policy:
  type: gp
  kernel: &anova_matern
    type: anova
    kernels:
      - {type: matern, nu: 2.5, lengthscale: 0.1, active_dims: [phase]}
      - type: integer
        warp: {type: uniform, low: 2, high: 6}
        kernel: {type: cosine, beta: 1.0}
        active_dims: [size]
      - {type: compound_symmetry, shared_variance: 0.1, category_variance: 1.0, active_dims: [letter]}
  noise: 0.001
  restarts: 4               # random restarts of L-BFGS-B: with 1, product+SE stops in a local optimum (R2 0.81)
evaluate:
  protocol: train_test
  test_fraction: 0.5
  stratify: [size]
  metrics: [r2, rmse, nlpd, coverage95]
  variants:
    anova_se:
      policy:
        type: gp
        noise: 0.001
        restarts: 4
        kernel:
          type: anova
          kernels: &se_parts
            - {type: se, lengthscale: 0.1, active_dims: [phase]}
            - type: integer
              warp: {type: uniform, low: 2, high: 6}
              kernel: {type: cosine, beta: 1.0}
              active_dims: [size]
            - {type: compound_symmetry, shared_variance: 0.1, category_variance: 1.0, active_dims: [letter]}
    product_se:
      policy: {type: gp, noise: 0.001, restarts: 4, kernel: {type: product, kernels: *se_parts}}
    sum_se:
      policy: {type: gp, noise: 0.001, restarts: 4, kernel: {type: sum, kernels: *se_parts}}
    product_matern:
      policy:
        type: gp
        noise: 0.001
        restarts: 4
        kernel:
          type: product
          kernels: &matern_parts
            - {type: matern, nu: 2.5, lengthscale: 0.1, active_dims: [phase]}
            - type: integer
              warp: {type: uniform, low: 2, high: 6}
              kernel: {type: cosine, beta: 1.0}
              active_dims: [size]
            - {type: compound_symmetry, shared_variance: 0.1, category_variance: 1.0, active_dims: [letter]}
    sum_matern:
      policy: {type: gp, noise: 0.001, restarts: 4, kernel: {type: sum, kernels: *matern_parts}}
    anova_weighted_se:
      policy:
        type: gp
        noise: 0.001
        restarts: 4
        kernel: {type: anova, order_variances: [1.0, 1.0, 1.0], kernels: *se_parts}
    anova_weighted_matern:
      policy:
        type: gp
        noise: 0.001
        restarts: 4
        kernel: {type: anova, order_variances: [1.0, 1.0, 1.0], kernels: *matern_parts}
  splits:
    interpolation: {train: {size: [3, 5]}, test: {size: [4]}}
    extrapolation: {train: {size: [5, 6]}, test: {size: [4]}}
