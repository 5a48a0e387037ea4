"""lfdkit-tiago: a simulated TIAGo for lfdkit (PyBullet, headless).

Modules: ``urdf_gen`` (lfdkit's own primitive-shape URDF), ``kinematics``
(pytorch-kinematics FK/Jacobians), ``sim`` (PyBullet plumbing), ``wbc`` (task
objects and the hierarchical QP cascade), ``admittance`` and
``admittance_stability`` (role-adaptive variable admittance and its stability
condition), ``base_follower`` (differential-drive base, Algorithm 3), ``door``
and ``door_task`` (the door scene and the door-opening run), ``backend`` (the
runtime object of the lfdkit backend), ``spec`` and ``plugin`` (lfdkit plumbing).
"""

__version__ = "0.1.0"
