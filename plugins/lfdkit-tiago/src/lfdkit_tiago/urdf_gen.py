"""Generator of lfdkit's own simplified TIAGo URDF (primitive shapes only).

The numbers (joint origins, axes, limits, masses, centres of mass and primitive
sizes) are facts from PAL Robotics' public robot description as tabulated in
``shared/robots/tiago-kinematics.md``; the XML is produced here, by lfdkit.
Configuration: single arm, wrist-2010 with the Schunk F/T sensor, PAL parallel
gripper, PMB-2 differential-drive base without the Gazebo suspension links.

Inertia tensors are those of the solid primitive with the link's mass, about
the listed centre of mass.  Run ``python -m lfdkit_tiago.urdf_gen`` to rewrite
``data/tiago.urdf`` (a test checks the packaged file matches this generator).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

HALF_PI = 1.570796
PI = 3.141593

Geom = tuple  # ("box", (sx, sy, sz), xyz, rpy) | ("cylinder", (r, l), xyz, rpy) | ("sphere", (r,), xyz, rpy)


@dataclass
class Link:
    """One URDF link: mass [kg], COM [m] in the link frame, primitive shapes."""

    name: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    geoms: list[Geom] = field(default_factory=list)
    inertia_geom: Geom | None = None  # primitive whose inertia is used (default: first geom)
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    friction: float | None = None  # lateral friction, applied by lfdkit_tiago.sim at load time


@dataclass
class Joint:
    """One URDF joint (limits in m or rad, m/s or rad/s, N or N m)."""

    name: str
    kind: Literal["fixed", "revolute", "prismatic", "continuous"]
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0
    damping: float = 0.0
    friction: float = 0.0


def _inertia(mass: float, geom: Geom | None) -> tuple[float, float, float]:
    """Principal inertia [kg m^2] of a solid primitive (axes of its own frame)."""
    if geom is None or mass <= 0.0:
        return (1e-5, 1e-5, 1e-5)
    kind, size = geom[0], geom[1]
    if kind == "box":
        sx, sy, sz = size
        return (mass * (sy**2 + sz**2) / 12, mass * (sx**2 + sz**2) / 12, mass * (sx**2 + sy**2) / 12)
    if kind == "cylinder":
        r, h = size
        ixx = mass * (3 * r**2 + h**2) / 12
        return (ixx, ixx, mass * r**2 / 2)
    r = size[0]
    i = 2.0 / 5.0 * mass * r**2
    return (i, i, i)


GREY = (0.75, 0.75, 0.75, 1.0)
DARK = (0.2, 0.2, 0.22, 1.0)
WHITE = (0.95, 0.95, 0.95, 1.0)
ORANGE = (0.95, 0.55, 0.1, 1.0)

LINKS: list[Link] = [
    Link("base_footprint", 0.01, geoms=[], rgba=DARK),
    Link("base_link", 28.26649, geoms=[("cylinder", (0.26, 0.275), (0, 0, 0.061), (0, 0, 0))], rgba=WHITE),
    Link("wheel_right_link", 1.82362, (0, 0, 0.00207), [("cylinder", (0.0985, 0.04), (0, 0, 0), (0, 0, 0))], rgba=DARK, friction=1.0),
    Link("wheel_left_link", 1.82362, (0, 0, -0.00207), [("cylinder", (0.0985, 0.04), (0, 0, 0), (0, 0, 0))], rgba=DARK, friction=1.0),
    Link("caster_front_right_link", 0.08855784, geoms=[("sphere", (0.025,), (0, 0, 0), (0, 0, 0))], rgba=DARK, friction=0.0),
    Link("caster_front_left_link", 0.08855784, geoms=[("sphere", (0.025,), (0, 0, 0), (0, 0, 0))], rgba=DARK, friction=0.0),
    Link("caster_back_right_link", 0.08855784, geoms=[("sphere", (0.025,), (0, 0, 0), (0, 0, 0))], rgba=DARK, friction=0.0),
    Link("caster_back_left_link", 0.08855784, geoms=[("sphere", (0.025,), (0, 0, 0), (0, 0, 0))], rgba=DARK, friction=0.0),
    Link(
        "torso_fixed_link",
        14.01360,
        (0.02435, -0.00464, 0.15900),
        [("box", (0.4, 0.25, 0.04), (0.085, 0, 0.02), (0, 0, 0)), ("box", (0.25, 0.25, 0.1), (0, 0, 0.05), (0, 0, 0))],
        inertia_geom=("box", (0.3, 0.25, 0.35), (0, 0, 0), (0, 0, 0)),
        rgba=WHITE,
    ),
    Link("torso_fixed_column_link", 0.01, geoms=[("box", (0.23, 0.23, 0.55), (0, 0, 0.275), (0, 0, 0))], rgba=GREY),
    Link(
        "torso_lift_link",
        6.93198,
        (0.04361, -0.00116, -0.17334),
        [
            ("box", (0.28, 0.335, 0.467), (-0.023, 0, -0.2335), (0, 0, 0)),
            ("box", (0.16, 0.13, 0.122), (0.16, 0, -0.061), (0, 0, 0)),
            ("box", (0.11, 0.111, 0.095), (0.154, 0.0145, -0.2115), (0, 0, 0)),
        ],
        rgba=WHITE,
    ),
    Link("arm_1_link", 1.563428, (0.061191, -0.022397, -0.012835), [("box", (0.23, 0.14, 0.12), (0.063, 0.018, -0.022), (0, 0, 0))], rgba=GREY),
    Link("arm_2_link", 1.800397, (0.030432, 0.000229, -0.005942), [("box", (0.134, 0.104, 0.108), (0.015, 0, 0.002), (0, 0, 0))], rgba=GREY),
    Link("arm_3_link", 1.8, (0.007418, -0.004361, -0.134194), [("cylinder", (0.06, 0.283), (-0.011, 0.004, -0.133), (0, 0, 0))], rgba=WHITE),
    Link("arm_4_link", 1.432697, (-0.095658, 0.014666, 0.018133), [("box", (0.244, 0.122, 0.108), (-0.070, 0.009, 0.023), (0, 0, 0))], rgba=GREY),
    # arm_5 COM: the source's z = -0.077 lies outside the link's body; the mesh centre z = +0.10 is used.
    Link("arm_5_link", 1.655819, (0.001078, -0.000151, 0.10), [("cylinder", (0.06, 0.18), (0, 0, 0.10), (0, 0, 0))], rgba=WHITE),
    Link("arm_6_link", 0.370063, (-0.000153, -0.003122, 0.000183), [("box", (0.09, 0.084, 0.045), (0.0025, 0, 0), (0, 0, 0))], rgba=GREY),
    Link("arm_7_link", 0.234252, (0.000010, -0.000003, -0.007774), [("cylinder", (0.03, 0.02), (0, 0, 0.0), (0, 0, 0))], rgba=DARK),
    Link("arm_tool_link", 0.1, geoms=[], inertia_geom=("sphere", (0.01,), (0, 0, 0), (0, 0, 0))),
    Link("wrist_ft_link", 0.1, geoms=[("cylinder", (0.0225, 0.0157), (0, 0, 0), (0, 0, 0))], rgba=ORANGE),
    Link("wrist_ft_tool_link", 0.1, geoms=[("cylinder", (0.025, 0.00975), (0, 0, 0), (0, HALF_PI, 0))], rgba=DARK),
    Link("gripper_link", 0.602660, (-0.000294, 0.000291, -0.033086), [("box", (0.103, 0.078, 0.116), (0, 0, -0.040), (0, 0, 0))], rgba=WHITE),
    Link("gripper_right_finger_link", 0.109980, (0.005, 0.0, -0.121013), [("box", (0.01, 0.05, 0.11), (0.005, 0, -0.165), (0, 0, 0))], rgba=DARK, friction=1.5),
    Link("gripper_left_finger_link", 0.109980, (-0.005, 0.0, -0.121013), [("box", (0.01, 0.05, 0.11), (-0.005, 0, -0.165), (0, 0, 0))], rgba=DARK, friction=1.5),
    Link("gripper_grasping_frame", 0.01, geoms=[]),
    Link("head_1_link", 0.62220, (-0.00508, 0.00237, 0.07229), [("box", (0.16, 0.086, 0.169), (0.010, 0, 0.088), (0, 0, 0))], rgba=WHITE),
    Link("head_2_link", 0.66123, (0.04700, 0.05542, 0.00022), [("box", (0.19, 0.173, 0.26), (0.012, 0.038, 0), (0, 0, 0))], rgba=WHITE),
    Link("head_front_camera_link", 0.2197, (-0.00936, -0.00003, -0.00273), geoms=[]),
]

JOINTS: list[Joint] = [
    Joint("base_footprint_joint", "fixed", "base_footprint", "base_link", (0, 0, 0.0985)),
    Joint("wheel_right_joint", "continuous", "base_link", "wheel_right_link", (0, -0.2022, 0), (-HALF_PI, 0, 0), velocity=10.152284, effort=6.0, damping=1.0, friction=2.0),
    Joint("wheel_left_joint", "continuous", "base_link", "wheel_left_link", (0, 0.2022, 0), (-HALF_PI, 0, 0), velocity=10.152284, effort=6.0, damping=1.0, friction=2.0),
    Joint("caster_front_right_joint", "fixed", "base_link", "caster_front_right_link", (0.1535, -0.102, -0.0735)),
    Joint("caster_front_left_joint", "fixed", "base_link", "caster_front_left_link", (0.1535, 0.102, -0.0735)),
    Joint("caster_back_right_joint", "fixed", "base_link", "caster_back_right_link", (-0.1895, -0.102, -0.0735)),
    Joint("caster_back_left_joint", "fixed", "base_link", "caster_back_left_link", (-0.1895, 0.102, -0.0735)),
    Joint("torso_fixed_joint", "fixed", "base_link", "torso_fixed_link", (-0.062, 0, 0.193)),
    Joint("torso_fixed_column_joint", "fixed", "base_link", "torso_fixed_column_link", (-0.062, 0, 0.195)),
    Joint("torso_lift_joint", "prismatic", "torso_fixed_link", "torso_lift_link", (0, 0, 0.597), lower=0.0, upper=0.35, velocity=0.07, effort=2000.0, damping=1000.0),
    Joint("arm_1_joint", "revolute", "torso_lift_link", "arm_1_link", (0.15505, 0.014, -0.151), (0, 0, -HALF_PI), lower=0.0, upper=2.748894, velocity=1.95, effort=43.0, damping=40.0, friction=1.0),
    Joint("arm_2_joint", "revolute", "arm_1_link", "arm_2_link", (0.125, 0.0195, -0.031), (HALF_PI, 0, 0), lower=-1.570796, upper=1.090831, velocity=1.95, effort=43.0, damping=40.0, friction=1.0),
    Joint("arm_3_joint", "revolute", "arm_2_link", "arm_3_link", (0.0895, 0, -0.0015), (-HALF_PI, 0, HALF_PI), lower=-3.534292, upper=1.570796, velocity=2.35, effort=26.0, damping=40.0, friction=1.0),
    Joint("arm_4_joint", "revolute", "arm_3_link", "arm_4_link", (-0.02, -0.027, -0.222), (-HALF_PI, -HALF_PI, 0), lower=-0.392699, upper=2.356194, velocity=2.35, effort=26.0, damping=40.0, friction=1.0),
    Joint("arm_5_joint", "revolute", "arm_4_link", "arm_5_link", (-0.162, 0.02, 0.027), (HALF_PI, -HALF_PI, -HALF_PI), lower=-2.094395, upper=2.094395, velocity=1.95, effort=3.0, damping=1.0, friction=1.0),
    Joint("arm_6_joint", "revolute", "arm_5_link", "arm_6_link", (0, 0, 0.15), (0, -HALF_PI, -HALF_PI), lower=-1.413717, upper=1.413717, velocity=1.76, effort=6.6, damping=1.0, friction=1.0),
    Joint("arm_7_joint", "revolute", "arm_6_link", "arm_7_link", (0, 0, 0), (HALF_PI, 0, HALF_PI), lower=-2.094395, upper=2.094395, velocity=1.76, effort=6.6, damping=1.0, friction=1.0),
    Joint("arm_tool_joint", "fixed", "arm_7_link", "arm_tool_link", (0, 0, 0.046), (HALF_PI, -HALF_PI, PI)),
    # the wrist F/T sensor: PyBullet measures the reaction wrench at this fixed joint
    Joint("wrist_ft_joint", "fixed", "arm_tool_link", "wrist_ft_link", (0.00785, 0, 0), (HALF_PI, 0, HALF_PI)),
    Joint("wrist_tool_joint", "fixed", "wrist_ft_link", "wrist_ft_tool_link", (0, 0, 0.012725), (-HALF_PI, -HALF_PI, 0)),
    Joint("gripper_joint", "fixed", "wrist_ft_tool_link", "gripper_link", (0.01, 0, 0), (HALF_PI, HALF_PI, -HALF_PI)),
    Joint("gripper_right_finger_joint", "prismatic", "gripper_link", "gripper_right_finger_link", (0, 0, 0), axis=(1, 0, 0), lower=0.0, upper=0.045, velocity=0.05, effort=16.0, damping=80.0, friction=2.0),
    Joint("gripper_left_finger_joint", "prismatic", "gripper_link", "gripper_left_finger_link", (0, 0, 0), axis=(-1, 0, 0), lower=0.0, upper=0.045, velocity=0.05, effort=16.0, damping=80.0, friction=2.0),
    Joint("gripper_grasping_frame_joint", "fixed", "gripper_link", "gripper_grasping_frame", (0, 0, -0.12), (-1.5708, 1.5708, 0)),
    Joint("head_1_joint", "revolute", "torso_lift_link", "head_1_link", (0.182, 0, 0), lower=-1.308997, upper=1.308997, velocity=3.0, effort=5.197, damping=0.5, friction=1.0),
    Joint("head_2_joint", "revolute", "head_1_link", "head_2_link", (0.005, 0, 0.098), (HALF_PI, 0, 0), lower=-1.047198, upper=0.785398, velocity=3.0, effort=2.77, damping=0.5, friction=1.0),
    Joint("head_front_camera_joint", "fixed", "head_2_link", "head_front_camera_link", (0.0908, 0.08, 0), (-HALF_PI, 0, 0)),
]


def _f(v: tuple[float, ...]) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _geom_xml(g: Geom) -> str:
    kind, size = g[0], g[1]
    if kind == "box":
        return f'<box size="{_f(size)}"/>'
    if kind == "cylinder":
        return f'<cylinder radius="{size[0]:.9g}" length="{size[1]:.9g}"/>'
    return f'<sphere radius="{size[0]:.9g}"/>'


def link_xml(link: Link) -> str:
    """URDF text of one link."""
    ig = link.inertia_geom if link.inertia_geom is not None else (link.geoms[0] if link.geoms else None)
    ixx, iyy, izz = _inertia(link.mass, ig)
    out = [f'  <link name="{link.name}">']
    out.append(
        f'    <inertial><origin xyz="{_f(link.com)}" rpy="0 0 0"/><mass value="{link.mass:.9g}"/>'
        f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>'
    )
    for i, g in enumerate(link.geoms):
        origin = f'<origin xyz="{_f(g[2])}" rpy="{_f(g[3])}"/>'
        out.append(
            f'    <visual>{origin}<geometry>{_geom_xml(g)}</geometry>'
            f'<material name="c_{link.name}"><color rgba="{_f(link.rgba)}"/></material></visual>'
        )
        out.append(f'    <collision>{origin}<geometry>{_geom_xml(g)}</geometry></collision>')
    out.append("  </link>")
    return "\n".join(out)


def joint_xml(j: Joint) -> str:
    """URDF text of one joint."""
    out = [f'  <joint name="{j.name}" type="{j.kind}">']
    out.append(f'    <parent link="{j.parent}"/><child link="{j.child}"/>')
    out.append(f'    <origin xyz="{_f(j.xyz)}" rpy="{_f(j.rpy)}"/>')
    if j.kind != "fixed":
        out.append(f'    <axis xyz="{_f(j.axis)}"/>')
        if j.kind == "continuous":
            out.append(f'    <limit effort="{j.effort:.9g}" velocity="{j.velocity:.9g}"/>')
        else:
            out.append(
                f'    <limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" effort="{j.effort:.9g}" velocity="{j.velocity:.9g}"/>'
            )
        out.append(f'    <dynamics damping="{j.damping:.9g}" friction="{j.friction:.9g}"/>')
    out.append("  </joint>")
    return "\n".join(out)


def urdf_text() -> str:
    """The whole URDF document as a string."""
    parts = [
        '<?xml version="1.0"?>',
        "<!-- lfdkit simplified TIAGo (generated by lfdkit_tiago.urdf_gen; primitive shapes, no meshes).",
        "     Numbers: PAL Robotics public robot description (Apache-2.0), via shared/robots/tiago-kinematics.md. -->",
        '<robot name="lfdkit_tiago">',
    ]
    parts += [link_xml(lk) for lk in LINKS]
    parts += [joint_xml(j) for j in JOINTS]
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def urdf_path() -> Path:
    """Path of the packaged URDF file."""
    return Path(__file__).resolve().parent / "data" / "tiago.urdf"


if __name__ == "__main__":  # pragma: no cover
    urdf_path().write_text(urdf_text())
    print(urdf_path())
