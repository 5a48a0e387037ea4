# Reaching towards goals on a table, learnt from recorded files: the task to copy for your own
# recordings. Six CSV demonstrations (tasks/data/reaching/, one file each, the format of
# docs/data-format.md) reach from the start (0, 0) to goals on an arc 0.45 m away; each file
# carries its goal as attrs ('# goal_x: 0.4111', '# goal_y: -0.183'). The files were written by
# lfdkit.data.reaching.write_task_files (a minimum-jerk teacher with a curved path, varying
# speed and sensor noise; a stand-in, not measured human data).
#
# The policy maps (phase, goal_x, goal_y) to the hand position (x, y): smooth in the phase and
# smooth in the goal, so it reaches goals it was not shown. Leave-one-demonstration-out measures
# exactly that: each goal is predicted from the other five (the two outermost by extrapolation).
name: reaching
description: reaching to new goals, learnt from CSV recordings (type files), leave-one-out
seed: 0
demonstrations:
  type: files
  paths: ["data/reaching/*.csv"]      # relative to this file's folder
inputs:
  - {name: phase, type: real}
  - {name: goal_x, type: real}        # attrs of the files (m)
  - {name: goal_y, type: real}
outputs: [x, y]                       # m
resample: 50
policy:
  type: gp
  kernel:
    type: product
    kernels:
      - {type: matern, nu: 2.5, lengthscale: 0.2, active_dims: [phase]}
      # a product learns one overall scale (scales: one, the default): the goal kernel's variance stays 1
      - {type: se, lengthscale: [0.3, 0.3], active_dims: [goal_x, goal_y]}
  noise: 0.001
  restarts: 2
evaluate:
  protocol: leave_one_out
  metrics: [rmse, r2, nlpd, coverage95]
