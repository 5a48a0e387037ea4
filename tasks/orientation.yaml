# Pouring from a bottle: a hand position (x, z) and a hand ORIENTATION, learnt from recorded files.
# Seven CSV demonstrations (tasks/data/orientation/, the format of docs/data-format.md) tilt a
# bottle from an upright grasp to a pouring angle between 60 and 150 degrees (the attr
# '# tilt: 1.0472', rad); the orientation is recorded as a unit quaternion (qx, qy, qz, qw). The
# files were written by lfdkit.data.pouring.write_task_files (a minimum-jerk teacher with a wrist
# twist, varying speed and sensor noise; a stand-in, not measured human data).
#
# The orientation is not learnt as four independent quaternion channels (whose predictions are
# not unit quaternions): `orientation_outputs` declares it, and the policy learns its tangent
# coordinates pour_tx, pour_ty, pour_tz (rad) at the reference rotation, the Karcher mean of the
# training demonstrations (refitted on every leave-one-out fold). lfdkit.data.orientation
# .predict_rotations maps a prediction back to exact rotations (docs/orientation.md).
name: orientation
description: pouring with an orientation output learnt in the tangent space, leave-one-out
seed: 0
demonstrations:
  type: files
  paths: ["data/orientation/*.csv"]     # relative to this file's folder
inputs:
  - {name: phase, type: real}
  - {name: tilt, type: real}            # attr of the files (rad)
orientation_outputs:
  - {name: pour, quaternion: [qx, qy, qz, qw]}
outputs: [x, z, pour_tx, pour_ty, pour_tz]   # m, m, rad, rad, rad
resample: 25
policy:
  type: gp
  kernel:
    type: product
    kernels:
      - {type: matern, nu: 2.5, lengthscale: 0.2, active_dims: [phase]}
      # in a product only one overall scale is identifiable: the tilt kernel's variance is fixed
      - {type: se, lengthscale: 1.0, variance: 1.0, fixed: [variance], active_dims: [tilt]}
  noise: 0.001
  restarts: 1
evaluate:
  protocol: leave_one_out
  metrics: [rmse, r2, nlpd, coverage95]
