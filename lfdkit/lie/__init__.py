"""SO(3) and SE(3) helpers (numpy): axis-angle <-> quaternion <-> rotation matrix (exp/log
maps), the canonical axis-angle set of thesis (6.27), rotation distances (the SO(3) geodesic by
default, the chordal distance, (6.30) as printed) and the pose distance (6.31); the chordal and Karcher means, logs at a reference and the right
Jacobian (orientation outputs, :mod:`lfdkit.data.orientation`). Used by the
SE(3) kernels of :mod:`lfdkit.gp.kernels.se3`."""

from lfdkit.lie.se3 import (canonical_pose, check_rho, pose_distance, pose_dot, pose_from_matrix,
                            pose_from_quaternion, pose_to_matrix, pose_to_quaternion)
from lfdkit.lie.so3 import (axis_angle_to_quat, canonical_axis_angle, chordal_distance, chordal_mean, exp_map,
                            geodesic_distance, hat, karcher_mean, log_map, matrix_to_quat,
                            pairwise_geodesic_distance, quat_to_axis_angle, quat_to_matrix, quaternion_arc_distance,
                            random_rotations, relative_log, right_jacobian, vee)

__all__ = [
    "axis_angle_to_quat", "canonical_axis_angle", "canonical_pose", "chordal_distance", "chordal_mean", "check_rho",
    "exp_map", "geodesic_distance", "hat", "karcher_mean", "log_map", "matrix_to_quat", "pairwise_geodesic_distance",
    "pose_distance", "pose_dot", "pose_from_matrix", "pose_from_quaternion", "pose_to_matrix",
    "pose_to_quaternion", "quat_to_axis_angle", "quat_to_matrix", "quaternion_arc_distance",
    "random_rotations", "relative_log", "right_jacobian", "vee",
]
