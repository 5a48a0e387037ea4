# The heteroscedastic GP of the LASA benchmark: the task's GP with a most-likely heteroscedastic
# task noise (thesis chapter 5), white (no correlation between phases).
type: gp
kernel: {type: matern, nu: 2.5, lengthscale: 0.2, variance: 1.0}
noise: 0.01
optimize: true
restarts: 2
uncertainty:
  type: heteroscedastic
