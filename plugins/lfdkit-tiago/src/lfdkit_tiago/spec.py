"""Task-file spec of the ``pybullet_tiago`` backend (plumbing only: no numerics here)."""

from __future__ import annotations

import warnings
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from lfdkit.spec.base import ComponentSpec
from lfdkit.spec.types import NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt, UnitFloat

StrictBool = Annotated[bool, Field(strict=True)]

#: door radii the default scene keeps inside the right arm's workspace (opened to 80 deg; 0.30-0.85 m tested), m
#: a rendered frame's width or height, pixels
ImageSide = Annotated[int, Field(strict=True, ge=16, le=4096)]
DoorRadius = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.3, le=0.9)]


class AdmittanceSpec(BaseModel):
    """Role-adaptive admittance of the six end-effector DoF (thesis (5.35)-(5.37)).

    Damping is critical-style, b = 2 zeta sqrt(m k).  The sufficient stability
    condition (5.40) (``docs/admittance-stability.md``) is checked when the task is
    validated: a violation is a warning, or an error with ``strict_stability: true``.
    """

    model_config = ConfigDict(extra="forbid")

    mass: PositiveFloat = Field(5.0, le=1e3, description="translational virtual inertia m, kg")
    inertia: PositiveFloat = Field(0.5, le=1e2, description="rotational virtual inertia, kg m^2")
    zeta: PositiveFloat = Field(1.2, le=10, description="damping ratio (>= 1: no oscillation, (5.23))")
    k_min: PositiveFloat = Field(60.0, le=1e5, description="follower (compliant) stiffness, N/m")
    k_max: PositiveFloat = Field(600.0, le=1e5, description="leader (stiff) stiffness, N/m")
    k_min_rot: PositiveFloat = Field(6.0, le=1e4, description="follower rotational stiffness, N m/rad")
    k_max_rot: PositiveFloat = Field(60.0, le=1e4, description="leader rotational stiffness, N m/rad")
    c1: PositiveFloat = Field(10.0, le=1e3, description="sigmoid steepness of the role factor (5.36)")
    c2: UnitFloat = Field(0.5, description="sigmoid centre in psi (5.36)")
    c3: PositiveFloat = Field(10.0, le=1e3, description="psi rise rate under interaction (5.37), 1/s")
    c4: PositiveFloat = Field(0.15, le=1e3, description="psi decay rate without interaction (5.37), 1/s")
    f_thresh: PositiveFloat = Field(25.0, le=1e4, description="force threshold of interaction, N")
    tau_thresh: PositiveFloat = Field(6.0, le=1e3, description="torque threshold of interaction, N m")
    stability_test: Literal["5.40", "profile"] = Field(
        "5.40", description="sufficient condition checked: (5.40), or the tighter profile test")

    @model_validator(mode="after")
    def _check_order(self) -> "AdmittanceSpec":
        for lo, hi in (("k_min", "k_max"), ("k_min_rot", "k_max_rot")):
            if getattr(self, hi) < getattr(self, lo):
                raise ValueError(f"{hi} ({getattr(self, hi):g}) must be >= {lo} ({getattr(self, lo):g}): "
                                 "the leader stiffness is the larger one")
        return self


class StiffnessSpec(BaseModel):
    """How the leader stiffness (k_max of (5.35)) is chosen along the phase.

    ``constant``: the admittance's k_max / k_max_rot (the other keys are not used).
    ``variance``: K in [k_min, k_max] from the policy's predictive variance along the phase,
    linear in log variance, stiff where it is small (thesis 4.4.3); translation from
    var_x + var_z, rotation from var_theta; rises limited to ``rate`` (map and stability:
    ``lfdkit_tiago.stiffness_schedule``, docs/tiago.md). Checked at validation against (5.40)
    with the rise rate added: c1 c4 (k_max - admittance.k_min)/4 + rate < 4 zeta k_f^1.5/(sqrt(m)(1 + 2 zeta^2)).
    """

    model_config = ConfigDict(extra="forbid")

    mode: Literal["constant", "variance"] = Field("constant", description="constant or variance-scheduled leader stiffness")
    k_min: PositiveFloat = Field(200.0, le=1e5, description="leader stiffness where the variance is largest, N/m")
    k_max: PositiveFloat = Field(600.0, le=1e5, description="leader stiffness where the variance is smallest, N/m")
    k_min_rot: PositiveFloat = Field(20.0, le=1e4, description="rotational k_min, N m/rad")
    k_max_rot: PositiveFloat = Field(60.0, le=1e4, description="rotational k_max, N m/rad")
    rate: NonNegativeFloat = Field(40.0, le=1e6, description="largest rise rate of the scheduled stiffness, N/(m s)")
    rate_rot: NonNegativeFloat = Field(4.0, le=1e5, description="largest rise rate, rotation, N m/(rad s)")
    var_lo: PositiveFloat | None = Field(None, description="x+z variance mapped to k_max, m^2 (default: smallest along the phase)")
    var_hi: PositiveFloat | None = Field(None, description="x+z variance mapped to k_min, m^2 (default: largest along the phase)")
    var_lo_rot: PositiveFloat | None = Field(None, description="theta variance mapped to k_max_rot, rad^2 (default: smallest)")
    var_hi_rot: PositiveFloat | None = Field(None, description="theta variance mapped to k_min_rot, rad^2 (default: largest)")

    @model_validator(mode="after")
    def _check_order(self) -> "StiffnessSpec":
        for lo, hi in (("k_min", "k_max"), ("k_min_rot", "k_max_rot"), ("var_lo", "var_hi"), ("var_lo_rot", "var_hi_rot")):
            a, b = getattr(self, lo), getattr(self, hi)
            if a is not None and b is not None and b < a:
                raise ValueError(f"{hi} ({b:g}) must be >= {lo} ({a:g})")
        return self


class TiagoBackendSpec(ComponentSpec):
    """Simulated TIAGo (PyBullet, headless) opening doors with the learnt hand policy.

    **What it does.** For each radius in ``door_radii`` a hinged, damped door is
    built; TIAGo grasps the handle and executes the policy through the
    role-adaptive admittance and the hierarchical QP whole-body controller
    (joint limits > self-collision > end-effector pose > torso > elbow), until
    the door reaches the target angle.  See ``docs/tiago.md``.

    **Runtime interface** (``build()`` returns :class:`lfdkit_tiago.backend.TiagoDoorBackend`)::

        metrics = backend.execute(policy, context)

    ``policy.predict(Xs)`` with ``Xs (n, 1)``: phases in [0, 1]; returns an object
    with ``.mean`` and ``.var`` of shape ``(n, 3)``: outputs ``x, z`` (m) and
    ``theta`` (rad) of the hand relative to the grasp on the closed door (x: initial
    pulling direction, z: in the door plane towards the hinge, theta: rotation
    about the vertical, positive opening; the convention of
    ``lfdkit.data.synthetic_door``).  If the policy has ``output_names``, columns
    are picked by name.

    ``context``: the run's :class:`lfdkit.context.ExecutionContext` (object
    attributes, or mapping keys when the backend is used on its own, all optional):
    ``files`` (the run's outputs: frames and plots are registered there before they
    are written; on its own, ``out_dir`` (pathlib.Path) and ``artifacts`` (a list
    the names are added to)), ``outputs`` (the policy's output names), ``attributes``
    (the demonstrations' common attributes: the door's target angle is their
    ``target_angle``, rad, as ``synthetic_door`` records it, when
    ``target_angle_deg`` is not set; else 80 deg), ``progress`` (a callable
    ``progress(fraction, message)`` or an object with ``note(text)``), and ``adapt``: a callable
    ``adapt(phases (k,), poses (k, 3)) -> new policy`` called every
    ``adapt_period_s`` with the hand poses observed so far (forward kinematics);
    without it the plain policy is executed (or, with ``via_points: true``, the
    policy conditioned on the observations through ``lfdkit.adaptation.via_points``).

    **Returns** a dict of numbers/lists: ``door_angle_deg``, ``door_target_deg``
    (first radius), ``door_error_deg_max``, ``door_radii_m``,
    ``door_angle_deg_per_radius``, ``ee_tracking_rmse_m`` (hand vs policy
    reference, worst radius), ``peak_force_n``, ``force_integral_n_s`` (integral of |F_ext| over
    the run, worst radius), ``joint_limit_violations``
    (joint-ticks outside the hard limits, all radii), ``wbc_tick_median_ms``,
    ``wbc_tick_p95_ms`` and a few more.
    """

    kind: ClassVar[str] = "backend"
    type: Literal["pybullet_tiago"] = "pybullet_tiago"
    door_radii: list[DoorRadius] = Field([0.55, 0.75], min_length=1, description="door radii to open, m (0.3-0.9)")
    target_angle_deg: PositiveFloat | None = Field(None, lt=120, description="door target angle, deg (default: the demonstrations' target_angle attribute, else 80)")
    hinge_damping: NonNegativeFloat = Field(3.0, le=100, description="viscous hinge damping, N m s/rad")
    hinge_friction: NonNegativeFloat = Field(0.2, le=50, description="Coulomb hinge friction, N m")
    door_mass: PositiveFloat = Field(8.0, le=100, description="door panel mass, kg")
    handle_height: PositiveFloat = Field(0.9, ge=0.7, le=1.1, description="handle height above the floor, m")
    duration_s: PositiveFloat = Field(6.0, ge=0.5, le=300, description="time for the policy phase 0 -> 1, s")
    settle_s: NonNegativeFloat = Field(2.0, le=60, description="extra time after the phase reaches 1, s")
    control_hz: PositiveFloat = Field(240.0, ge=60, le=1000, description="control and physics rate, Hz")
    adapt_period_s: PositiveFloat = Field(0.25, le=300, description="period of online observation/adaptation, s")
    arc_retarget: StrictBool = Field(
        True, description="re-target the reference onto the door arc fitted to the observed hand positions")
    via_points: StrictBool = Field(
        False, description="without an 'adapt' in the context, condition the policy on the observed hand poses "
                           "with lfdkit.adaptation.via_points (thesis 6.6.1)")
    via_variance: PositiveFloat = Field(1e-5, ge=1e-12, le=1.0, description="variance of those via-points, output units squared")
    policy_samples: PositiveInt = Field(401, ge=2, le=100_000, description="phases at which the policy is evaluated (evenly in [0, 1])")
    kinematics: Literal["pytorch_kinematics", "pybullet"] = Field(
        "pytorch_kinematics", description="source of the TCP pose/Jacobian in the control tick (equal to 1e-6)")
    torso_height: NonNegativeFloat = Field(0.2, le=0.35, description="torso lift reference (level 4), m")
    frames: NonNegativeInt = Field(4, le=100, description="rendered frames per radius (PNG)")
    image_size: tuple[ImageSide, ImageSide] = Field((320, 240), description="frame width, height in pixels")
    admittance: AdmittanceSpec = Field(default_factory=AdmittanceSpec, description="admittance parameters")
    strict_stability: StrictBool = Field(False, description="make a violated admittance stability condition an error")
    stiffness: StiffnessSpec = Field(default_factory=StiffnessSpec,
                                     description="leader stiffness: constant, or scheduled from the policy's variance")

    @field_validator("stiffness")
    @classmethod
    def _check_schedule(cls, v: StiffnessSpec, info: ValidationInfo) -> StiffnessSpec:
        """A variance schedule must keep (5.40) with its rise rate (always an error, one line)."""
        adm = info.data.get("admittance")
        if v.mode != "variance" or adm is None:  # a broken admittance is reported on its own
            return v
        from lfdkit_tiago.stiffness_schedule import schedule_condition

        for label, m, k_f, k_hi, k_lo, rate, unit, sfx in (
            ("translational", adm.mass, adm.k_min, v.k_max, v.k_min, v.rate, "N/(m s)", ""),
            ("rotational", adm.inertia, adm.k_min_rot, v.k_max_rot, v.k_min_rot, v.rate_rot, "N m/(rad s)", "_rot"),
        ):
            if k_lo < k_f:
                raise ValueError(f"k_min{sfx} ({k_lo:g}) is below the follower stiffness admittance.k_min{sfx} "
                                 f"({k_f:g}): the scheduled leader stiffness must not be the more compliant one")
            lhs, rhs, holds = schedule_condition(m, adm.zeta, k_f, k_hi, adm.c1, adm.c4, rate)
            if not holds:
                raise ValueError(
                    f"{label} variance schedule violates the stability condition (5.40) with its rise rate: "
                    f"c1 c4 (k_max{sfx} - admittance.k_min{sfx})/4 + rate{sfx} = {lhs:.4g} >= "
                    f"4 zeta k_min^1.5/(sqrt(m)(1 + 2 zeta^2)) = {rhs:.4g} {unit}; lower k_max{sfx} or rate{sfx}, "
                    f"or raise admittance.k_min{sfx}")
        return v

    @model_validator(mode="after")
    def _check_times(self) -> "TiagoBackendSpec":
        if self.adapt_period_s * self.control_hz < 1.0 - 1e-9:
            raise ValueError(f"adapt_period_s ({self.adapt_period_s:g} s) is shorter than one control tick "
                             f"(1/control_hz = {1.0 / self.control_hz:.4g} s)")
        if self.adapt_period_s > self.duration_s:
            raise ValueError(f"adapt_period_s ({self.adapt_period_s:g} s) is longer than duration_s "
                             f"({self.duration_s:g} s): the hand would never be observed during the motion")
        return self

    @model_validator(mode="after")
    def _check_admittance(self) -> "TiagoBackendSpec":
        from lfdkit_tiago.admittance_stability import check_admittance_stability

        problems = check_admittance_stability(self.admittance, condition=self.admittance.stability_test)
        if problems:
            if self.strict_stability:
                raise ValueError("admittance: " + "; ".join(problems))
            for msg in problems:
                # located at the setting, not at pydantic's frame (whose source line would be printed too)
                warnings.warn_explicit(f"pybullet_tiago admittance: {msg} (strict_stability: true makes this an error)",
                                       UserWarning, filename="execute.admittance", lineno=0, module="lfdkit_tiago")
        return self

    def task_problems(self, task: Any) -> list[tuple[tuple[Any, ...], str]]:
        """Cross-section check for ``lfdkit validate``: the task's outputs must hold x, z, theta."""
        missing = [o for o in ("x", "z", "theta") if o not in list(task.outputs)]  # door_task.OUTPUTS
        if missing:
            return [((), f"the task's outputs {list(task.outputs)} lack {', '.join(missing)}: pybullet_tiago "
                         "executes a hand policy with the outputs x, z (m) and theta (rad); "
                         "use outputs: [x, z, theta]")]
        return []

    def build(self) -> Any:
        from lfdkit_tiago.backend import TiagoDoorBackend

        return TiagoDoorBackend(self.model_dump())

