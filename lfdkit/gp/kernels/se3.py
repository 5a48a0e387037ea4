"""Kernels over rigid-body motions SE(3), thesis 6.1.3 (6.29)-(6.33).

Inputs are poses ``s = (theta u, v)``, 6 columns: an axis-angle rotation (radians) and a
translation; with 3 columns a kernel sees rotations only (SO(3); the distance is then
``sqrt(rho1) d_rot``, so use ``rho: [1, 0]``). See :mod:`lfdkit.lie`.

- :class:`SE3Stationary` (``type: se3``): ``k = variance * g(d_s / lengthscale)`` with the pose
  distance (6.31) ``d_s = sqrt(rho1 d_rot^2 + rho2 |v - v'|^2)`` and ``g`` the SE or a Matérn
  profile; ``d_rot`` is the rotation ``metric`` below (default the chordal ``2 sin(d_geo / 2)``).
  With ``form: se`` this is (6.33) (noise left to the policy), exactly so for ``metric: so3``.
- :class:`SE3Dot` (``type: se3_dot``): the dot product (6.29) on the canonical axis-angle
  vectors, ``k = bias + variance * (rho1 <r, r'> + rho2 <v, v'>)``.

Positive definiteness and the rotation metric (read this before choosing ``metric``)
-------------------------------------------------------------------------------------
A stationary profile of a rotation distance is a class function ``f(theta)`` of the relative
angle; it is positive definite iff every coefficient of its character expansion on SO(3) is
>= 0 (:mod:`lfdkit.gp.kernels.so3_spectrum`). Integrating by parts, those coefficients behave
like ``4 f'(pi) (-1)^l / (2l+1)^2`` for large ``l``, so any profile with ``f'(pi) != 0`` has
negative ones:

- ``metric: chordal`` (default): ``d = 2 sin(d_geo / 2) = |R - R'|_F / sqrt(2)``, the chord of the
  geodesic angle (equal to it up to ``d_geo^3 / 24``). ``g(d)`` is the SE or Matérn kernel of a
  Euclidean distance between the embedded points ``(sqrt(rho1 / 2) R, sqrt(rho2) v)`` of
  ``R^9 x R^3``, so by Schoenberg's theorem it is **positive definite for every lengthscale**
  (SE and Matérn are positive definite on every ``R^n``; the restriction to a subset stays so).
- ``metric: so3``: the geodesic angle itself, in [0, pi]. ``f'(pi) = g'(pi / ell) / ell != 0``:
  **not positive definite at any lengthscale**, for SE and every Matérn.
- ``metric: quaternion``: (6.30) as printed, ``2 arccos <q, q'>`` on the quaternions (``w >= 0``)
  of the canonical axis-angle vectors: twice the great-circle distance on S^3, in [0, 2 pi],
  discontinuous where a rotation crosses the angle pi (rotations by pi - e about u and about -u
  are 2e apart on SO(3), 2 pi - 2e by (6.30)). On SO(3) it is the S^3 kernel restricted to the
  hemisphere w >= 0. Matérn 1/2 is positive definite on S^3 for every lengthscale, so also on
  SO(3); SE and Matérn 3/2, 5/2 are not on S^3 at any lengthscale, and the hemisphere keeps the
  nearly antipodal pairs that make them fail (Gram matrices of rotations near pi about u and -u
  have negative eigenvalues, tests/gp/test_se3.py). Their limits below are those of S^3.

A kernel that is not positive definite is refused (``ValueError``) unless ``allow_indefinite=True``.
Such a kernel is then kept where its most negative spectral coefficient, bounded over *all*
coefficients (:func:`~lfdkit.gp.kernels.so3_spectrum.spectrum_bounds`), is above -1e-12 of the
first: rotation lengthscales up to :data:`PD_LENGTHSCALE_LIMIT` (radians). The rotation part of
(6.31) is scaled by ``rho1``, so the limit applies to ``lengthscale / sqrt(rho1)`` and the
default upper bound of ``lengthscale`` is ``limit * sqrt(rho1)``; above it the kernel warns
(:class:`NotPositiveDefiniteWarning`) and :attr:`SE3Stationary.pd_hint` holds the advice a
failing Cholesky prints.

============  =====  ==========  ==========  ==========
metric        SE     Matérn 1/2  Matérn 3/2  Matérn 5/2
============  =====  ==========  ==========  ==========
chordal       PD     PD          PD          PD
so3           0.45   0.40        0.30        0.30
quaternion    0.95   PD          1.1         0.85
============  =====  ==========  ==========  ==========

(PD: positive definite for every lengthscale; a number: indefinite, limit of the -1e-12 range.)
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import numpy as np
import torch

from lfdkit.gp.kernels.base import pd_hints, Kernel
from lfdkit.gp.kernels.so3_spectrum import METRICS, profile, so3_spectrum, spectrum_bounds
from lfdkit.gp.params import DEFAULT_BOUNDS, Parameter

FORMS = ("se", "matern")
#: The rotation metric a kernel gets by default: positive definite for every profile and lengthscale.
DEFAULT_METRIC = "chordal"
#: (metric, profile) pairs that are positive definite for every lengthscale (profile "se" or the
#: Matérn nu): the chordal metric by Schoenberg's theorem, Matérn 1/2 on S^3 for (6.30).
POSITIVE_DEFINITE: frozenset[tuple[str, str | float]] = frozenset(
    {("chordal", "se"), ("chordal", 0.5), ("chordal", 1.5), ("chordal", 2.5), ("quaternion", 0.5)})
#: Largest rotation lengthscale (radians, on a 0.05 grid) up to which the spectrum, bounded over all
#: its coefficients by :func:`spectrum_bounds`, stays above -1e-12 of the first: (metric, profile) ->
#: limit. ``inf`` for the positive definite pairs. tests/gp/test_so3_spectrum.py recomputes it.
PD_LENGTHSCALE_LIMIT: dict[tuple[str, str | float], float] = {
    **{key: math.inf for key in POSITIVE_DEFINITE},
    ("so3", "se"): 0.45, ("so3", 0.5): 0.40, ("so3", 1.5): 0.30, ("so3", 2.5): 0.30,
    ("quaternion", "se"): 0.95, ("quaternion", 1.5): 1.1, ("quaternion", 2.5): 0.85,
}


def profile_key(form: str, nu: float) -> str | float:
    """The profile key of the tables: ``"se"`` or the Matérn ``nu``."""
    return "se" if form == "se" else float(nu)


def indefinite_reason(metric: str, form: str, nu: float) -> str | None:
    """Why ``g(d / ell)`` with this metric is not positive definite at any lengthscale, or None."""
    if (metric, profile_key(form, nu)) in POSITIVE_DEFINITE:
        return None
    name = "SE" if form == "se" else f"Matérn {float(nu):g}"
    where = "SO(3) geodesic angle" if metric == "so3" else "quaternion metric (6.30)"
    return (f"se3 {name} on the {where} is not positive definite at any lengthscale (its spectrum has "
            f"negative coefficients, see docs/kernels.md); use metric: chordal (the default, positive definite "
            f"for every lengthscale) or set allow_indefinite: true")


#: Starting lengthscale of :class:`SE3Stationary` (radians), clipped into its bounds.
DEFAULT_LENGTHSCALE = 0.2


class NotPositiveDefiniteWarning(UserWarning):
    """An indefinite SE(3) kernel (``allow_indefinite``) is evaluated at a lengthscale where its
    negative spectral coefficients exceed 1e-12 of the first (above :data:`PD_LENGTHSCALE_LIMIT`)."""


def _quat(r: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(w (n,), v (n, 3)) of axis-angle rows r (n, 3)."""
    theta = torch.linalg.norm(r, dim=-1)
    small = theta < 1e-6
    s = torch.where(small, 0.5 - theta**2 / 48.0, torch.sin(0.5 * theta) / torch.where(small, 1.0, theta))
    return torch.cos(0.5 * theta), r * s[:, None]


def _canonical(r: torch.Tensor) -> torch.Tensor:
    from lfdkit.lie.so3 import canonical_axis_angle

    return torch.as_tensor(canonical_axis_angle(r.detach().numpy()), dtype=r.dtype)


def rotation_distance(A: torch.Tensor, B: torch.Tensor, metric: str = DEFAULT_METRIC) -> torch.Tensor:
    """Pairwise rotation distance (n1, n2) between axis-angle rows A (n1, 3), B (n2, 3), radians:
    ``chordal`` ``2 sin(theta/2)`` in [0, 2], ``so3`` the angle theta of ``A^T B`` in [0, pi],
    ``quaternion`` (6.30) in [0, 2 pi] (see the module docstring)."""
    if metric == "quaternion":
        A, B = _canonical(A), _canonical(B)
    w1, v1 = _quat(A)
    w2, v2 = _quat(B)
    dot = w1[:, None] * w2[None, :] + v1 @ v2.T
    vec = (w1[:, None, None] * v2[None, :, :] - w2[None, :, None] * v1[:, None, :]
           - torch.linalg.cross(v1[:, None, :].expand(-1, B.shape[0], -1), v2[None, :, :].expand(A.shape[0], -1, -1)))
    s = torch.linalg.norm(vec, dim=-1)  # sin(theta / 2) of the relative rotation
    if metric == "chordal":
        return 2.0 * s
    return 2.0 * torch.atan2(s, dot.abs() if metric == "so3" else dot)


def _check_columns(X: torch.Tensor, name: str) -> None:
    if X.shape[1] not in (3, 6):
        raise ValueError(f"{name} needs 6 columns (axis-angle, translation) or 3 (rotation only), got {X.shape[1]}")


def _rho(rho: Sequence[float]) -> tuple[float, float]:
    from lfdkit.lie.se3 import check_rho

    return check_rho(rho)


def example_poses(n: int, rng: np.random.Generator, columns: int = 6) -> np.ndarray:
    """Random poses (n, 6): Haar rotations (angles up to pi) and standard normal translations
    (half of the rows near the first ones, so that close pairs occur too)."""
    from lfdkit.lie.so3 import exp_map, log_map, random_rotations

    r = random_rotations(n, rng)
    k = n // 2
    if k:
        near = log_map(exp_map(r[:k]) @ exp_map(0.1 * rng.standard_normal((k, 3))))
        r[n - k:] = near
    if columns == 3:
        return r
    return np.concatenate([r, rng.standard_normal((n, 3))], axis=1)


def _pose_dim_hint(kernel: Kernel) -> int:
    """6 pose columns, or as many as reach the last of ``active_dims`` (e.g. 7 for ``[1..6]``)."""
    return 6 if kernel.active_dims is None else max(kernel.active_dims) + 1


def _example_pose_inputs(kernel: Kernel, n: int, rng: np.random.Generator) -> np.ndarray:
    """Inputs (n, d) with poses in the kernel's ``active_dims`` (6 or 3 of them, at any offset)."""
    return kernel._inputs_on_active_dims(
        example_poses(n, rng, 6 if kernel.active_dims is None else len(kernel.active_dims)), rng)


class SE3Stationary(Kernel):
    """Stationary kernel on the SE(3) pose distance (6.31); with ``form="se"`` the kernel (6.33).

    Args:
        form: ``"se"`` or ``"matern"``.
        nu: Matérn smoothness 0.5, 1.5 or 2.5 (``form="matern"`` only).
        lengthscale: positive, in radians for the rotation part. ``None`` (default):
            :data:`DEFAULT_LENGTHSCALE` clipped into the lengthscale bounds (1 % inside them), e.g.
            ``0.45 sqrt(0.1) / 1.01 = 0.141`` for SE, ``metric="so3"``, ``rho = (0.1, 0.9)``. A given
            value outside the bounds is a ``ValueError``.
        variance: signal variance.
        rho: (rotation, translation) weights >= 0 summing to 1, not optimised (6.31).
        metric: ``"chordal"`` (default; ``2 sin(d_geo / 2)``, positive definite for every
            lengthscale), ``"so3"`` (the geodesic angle) or ``"quaternion"`` ((6.30) as printed).
        allow_indefinite: accept a metric and profile that are not positive definite (``so3``;
            ``quaternion`` except Matérn 1/2); without it they are a ``ValueError``. The lengthscale
            is then bounded by ``PD_LENGTHSCALE_LIMIT * sqrt(rho1)`` unless ``bounds`` say otherwise.
        active_dims: the 6 (or 3) pose columns.
    """

    type_name = "se3"
    scale_parameters = ("variance",)
    input_type = "se3"

    def __init__(self, form: str = "se", nu: float = 2.5, lengthscale: float | Parameter | None = None,
                 variance: float | Parameter = 1.0, rho: Sequence[float] = (0.5, 0.5),
                 metric: str = DEFAULT_METRIC, allow_indefinite: bool = False,
                 active_dims: Sequence[int] | None = None, **hp: Any):
        if form not in FORMS:
            raise ValueError(f"se3 form must be one of {FORMS}, got {form!r}")
        if float(nu) not in (0.5, 1.5, 2.5):
            raise ValueError(f"se3 nu must be 0.5, 1.5 or 2.5, got {nu!r}")
        if metric not in METRICS:
            raise ValueError(f"se3 metric must be one of {METRICS}, got {metric!r}")
        self.form, self.nu, self.metric = form, float(nu), metric
        self.rho = _rho(rho)
        self.allow_indefinite = bool(allow_indefinite)
        reason = indefinite_reason(metric, form, nu)
        self._metric_pd = reason is None  # metric, form and nu are fixed: decided once
        if reason and self.rho[0] > 0 and not self.allow_indefinite:
            raise ValueError(reason)
        bounds = dict(hp.pop("bounds", None) or {})
        derived = "lengthscale" not in bounds
        bounds.setdefault("lengthscale", (DEFAULT_BOUNDS[0], min(self.default_upper_bound(), DEFAULT_BOUNDS[1])))
        super().__init__(active_dims=active_dims, bounds=bounds, **hp)
        if lengthscale is None:  # the default start lies (just) inside the bounds it derives
            lo, hi = bounds["lengthscale"]
            lengthscale = min(max(DEFAULT_LENGTHSCALE, lo * 1.01), hi / 1.01)
        try:
            self._add_parameter("lengthscale", lengthscale)
        except ValueError as exc:
            if not derived:
                raise
            raise ValueError(f"{exc} (the default upper bound {self.pd_limit} rad * sqrt(rho1) = "
                             f"{self.default_upper_bound():.3g} keeps the indefinite kernel within -1e-12 of "
                             f"positive definite; set bounds.lengthscale to go above it, or use metric: "
                             f"chordal)") from None
        self._add_parameter("variance", variance)
        self._warned = False

    # ------------------------------------------------------------- validity
    @property
    def pd_limit(self) -> float:
        """Largest rotation lengthscale (radians) with the spectrum above -1e-12 (inf: always PD)."""
        return PD_LENGTHSCALE_LIMIT[(self.metric, profile_key(self.form, self.nu))]

    def default_upper_bound(self) -> float:
        """``pd_limit * sqrt(rho1)``: the largest lengthscale keeping the kernel within -1e-12 of PD."""
        r1 = self.rho[0]
        return DEFAULT_BOUNDS[1] if r1 == 0 or math.isinf(self.pd_limit) else self.pd_limit * math.sqrt(r1)

    @property
    def effective_rotation_lengthscale(self) -> float:
        """``lengthscale / sqrt(rho1)`` (inf when rho1 = 0)."""
        ls = float(self.lengthscale.numpy())
        return math.inf if self.rho[0] == 0 else ls / math.sqrt(self.rho[0])

    @property
    def is_positive_definite(self) -> bool:
        """Whether the kernel is positive definite (for every lengthscale): a positive definite
        metric and profile, or ``rho1 = 0`` (no rotation part)."""
        return self.rho[0] == 0 or self._metric_pd

    @property
    def within_pd_limit(self) -> bool:
        """Positive definite, or indefinite with the current lengthscale inside :attr:`pd_limit`."""
        return self.is_positive_definite or self.effective_rotation_lengthscale <= self.pd_limit * (1 + 1e-9)

    @property
    def pd_hint(self) -> str | None:
        """Advice for a failing Cholesky, or None while the kernel is within its limit."""
        if self.within_pd_limit:
            return None
        name = "SE" if self.form == "se" else f"Matérn {self.nu}"
        return (f"the se3 kernel ({name}, metric {self.metric}) is not positive definite, and its negative "
                f"eigenvalues exceed 1e-12 above rotation lengthscales {self.pd_limit} rad, but lengthscale / "
                f"sqrt(rho1) = {self.effective_rotation_lengthscale:.3g}: use metric: chordal (positive definite "
                f"for every lengthscale), or lengthscale <= {self.default_upper_bound():.3g} (its default upper "
                f"bound) or a larger rho1")

    # ---------------------------------------------------------------- maths
    def distance(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        """Pose distance (6.31) with ``d_rot`` of :attr:`metric`, (n1, n2); for 3 columns ``sqrt(rho1) d_rot``."""
        _check_columns(X1, "se3")
        dg = rotation_distance(X1[:, :3], X2[:, :3], self.metric)
        if X1.shape[1] == 3:
            return math.sqrt(self.rho[0]) * dg
        dv2 = torch.cdist(X1[:, 3:], X2[:, 3:], compute_mode="donot_use_mm_for_euclid_dist") ** 2
        return torch.sqrt(torch.clamp(self.rho[0] * dg * dg + self.rho[1] * dv2, min=0.0))

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        if not self._warned and X1 is X2 and not self.within_pd_limit:
            self._warned = True
            warnings.warn(self.pd_hint or "", NotPositiveDefiniteWarning, stacklevel=3)
        d = self.distance(X1, X2)
        return self.variance.value * profile(self.form, self.nu, d / self.lengthscale.value)

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        _check_columns(X, "se3")
        return self.variance.value.expand(X.shape[0])

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return _example_pose_inputs(self, n, rng)

    def input_dim_hint(self) -> int:
        return _pose_dim_hint(self)

    def spec_extra(self) -> dict[str, Any]:
        out: dict[str, Any] = {"form": self.form}
        if self.form == "matern":
            out["nu"] = self.nu
        out["rho"] = list(self.rho)
        out["metric"] = self.metric
        if self.allow_indefinite:
            out["allow_indefinite"] = True
        return out


class SE3Dot(Kernel):
    """Dot-product kernel (6.29) on canonical poses: ``bias + variance * (rho1 <r, r'> + rho2 <v, v'>)``.

    The rotation vectors are first mapped to ``B~pi(0)`` (6.27), so that each rotation has one
    representative. Args as :class:`lfdkit.gp.kernels.linear.Linear`, plus ``rho``.
    """

    type_name = "se3_dot"
    scale_parameters = ("variance", "bias")
    input_type = "se3"

    def __init__(self, variance: float | Parameter = 1.0, bias: float | Parameter = 0.0,
                 rho: Sequence[float] = (0.5, 0.5), active_dims: Sequence[int] | None = None, **hp: Any):
        super().__init__(active_dims=active_dims, **hp)
        self.rho = _rho(rho)
        self._add_parameter("variance", variance)
        if isinstance(bias, Parameter) or float(bias) > 0:
            self._add_parameter("bias", bias)

    def _features(self, X: torch.Tensor) -> torch.Tensor:
        _check_columns(X, "se3_dot")
        r = _canonical(X[:, :3]) * math.sqrt(self.rho[0] if X.shape[1] == 6 else 1.0)
        if X.shape[1] == 3:
            return r
        return torch.cat([r, X[:, 3:] * math.sqrt(self.rho[1])], dim=1)

    def _bias(self) -> torch.Tensor | float:
        return self._params["bias"].value if "bias" in self._params else 0.0

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        return self._bias() + self.variance.value * (self._features(X1) @ self._features(X2).T)

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        F = self._features(X)
        return self._bias() + self.variance.value * (F * F).sum(1)

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return _example_pose_inputs(self, n, rng)

    def input_dim_hint(self) -> int:
        return _pose_dim_hint(self)

    def spec_extra(self) -> dict[str, Any]:
        return {"rho": list(self.rho)}

    def to_spec(self) -> dict[str, Any]:
        spec = super().to_spec()
        spec.setdefault("bias", 0.0)
        return spec


__all__ = ["DEFAULT_LENGTHSCALE", "DEFAULT_METRIC", "NotPositiveDefiniteWarning", "PD_LENGTHSCALE_LIMIT",
           "POSITIVE_DEFINITE", "SE3Dot", "SE3Stationary", "indefinite_reason", "pd_hints", "profile", "profile_key",
           "rotation_distance", "so3_spectrum", "spectrum_bounds"]
