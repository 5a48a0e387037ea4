"""Kernels over rigid-body motions SE(3), thesis 6.1.3 (6.29)-(6.33).

Inputs are poses ``s = (theta u, v)``, 6 columns: an axis-angle rotation (radians) and a
translation; with 3 columns a kernel sees rotations only (SO(3); the distance is then
``sqrt(rho1) d_geo``, so use ``rho: [1, 0]``). See :mod:`lfdkit.lie`.

- :class:`SE3Stationary` (``type: se3``): ``k = variance * g(d_s / lengthscale)`` with the pose
  distance (6.31) ``d_s = sqrt(rho1 d_geo^2 + rho2 |v - v'|^2)`` and ``g`` the SE or a Matérn
  profile; with ``form: se`` this is exactly (6.33) (noise left to the policy).
- :class:`SE3Dot` (``type: se3_dot``): the dot product (6.29) on the canonical axis-angle
  vectors, ``k = bias + variance * (rho1 <r, r'> + rho2 <v, v'>)``.

Positive definiteness (read this before choosing a lengthscale)
---------------------------------------------------------------
A stationary profile of a *geodesic* distance on a curved space is not positive definite for
every lengthscale. On SO(3) a function of the relative angle, ``f(theta)``, is positive
definite iff every coefficient ``lambda_l = (1/(2l+1)) int f(theta) chi_l(theta) dmu(theta)``
of its character expansion is >= 0 (``chi_l`` the characters of SO(3), ``dmu`` the Haar
measure); :func:`so3_spectrum` computes them. They give the largest rotation lengthscale for
which the kernel is positive definite to within 1e-12 (relative), :data:`PD_LENGTHSCALE_LIMIT`
(radians):

============  ======  =========  =========  =========
metric        SE      Matérn 1/2 Matérn 3/2 Matérn 5/2
============  ======  =========  =========  =========
``so3``       0.40    0.70       0.45       0.40
``quaternion``0.80    any        1.2        0.90
============  ======  =========  =========  =========

Above the limit negative eigenvalues appear and grow quickly (SE on ``so3``: -3e-4 of the
largest at lengthscale 1, -4e-3 at 1.5). The rotation part of (6.31) is scaled by ``rho1``,
so the limit applies to the *effective rotation lengthscale* ``lengthscale / sqrt(rho1)``.
Therefore the default upper bound of ``lengthscale`` is ``limit * sqrt(rho1)``: the optimiser
stays where the kernel is valid. Setting ``bounds`` above it is allowed but warns
(:class:`NotPositiveDefiniteWarning`) when the kernel is evaluated there, and
:attr:`SE3Stationary.pd_hint` holds the advice a failing Cholesky should print.

``metric: so3`` (default) is the true geodesic distance of SO(3), the angle of ``R^T R'`` in
[0, pi]. ``metric: quaternion`` is (6.30) as printed in the thesis: ``2 arccos <q, q'>`` on the
quaternions of the canonical axis-angle vectors, which is twice the great-circle distance on
the unit-quaternion sphere S^3 (in [0, 2 pi]). It is positive definite for longer lengthscales
(the limits of S^3), but it is discontinuous where a rotation crosses angle pi: two rotations
by pi - e about u and about -u are 2e apart on SO(3) and 2 pi - 2e apart by (6.30).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import numpy as np
import torch

from lfdkit.gp.kernels.base import pd_hints, Kernel
from lfdkit.gp.params import DEFAULT_BOUNDS, Parameter

FORMS = ("se", "matern")
METRICS = ("so3", "quaternion")
#: Largest rotation lengthscale (radians) with a non-negative SO(3) / S^3 spectrum (to 1e-12):
#: (metric, profile) -> limit, profile "se" or the Matérn nu. ``inf``: positive definite for all.
PD_LENGTHSCALE_LIMIT: dict[tuple[str, str | float], float] = {
    ("so3", "se"): 0.40, ("so3", 0.5): 0.70, ("so3", 1.5): 0.45, ("so3", 2.5): 0.40,
    ("quaternion", "se"): 0.80, ("quaternion", 0.5): math.inf, ("quaternion", 1.5): 1.2,
    ("quaternion", 2.5): 0.90,
}


#: Starting lengthscale of :class:`SE3Stationary` (radians), clipped into its bounds.
DEFAULT_LENGTHSCALE = 0.2


class NotPositiveDefiniteWarning(UserWarning):
    """An SE(3) kernel is evaluated at a lengthscale where it is not positive definite."""


def profile(form: str, nu: float, r: Any) -> Any:
    """``g(r)`` of the SE (``exp(-r^2/2)``) or Matérn-``nu`` profile; numpy or torch ``r``."""
    lib = torch if isinstance(r, torch.Tensor) else np
    if form == "se":
        return lib.exp(-0.5 * r * r)
    if nu == 0.5:
        return lib.exp(-r)
    if nu == 1.5:
        s = math.sqrt(3.0) * r
        return (1.0 + s) * lib.exp(-s)
    s = math.sqrt(5.0) * r
    return (1.0 + s + s * s / 3.0) * lib.exp(-s)


def so3_spectrum(form: str = "se", lengthscale: float = 1.0, nu: float = 2.5, metric: str = "so3",
                 n_coefficients: int = 80, n_grid: int = 100001) -> np.ndarray:
    """Spectrum of the rotation kernel ``g(d / lengthscale)``: ``lambda_l / lambda_0``.

    For ``metric="so3"``, ``l = 0..n_coefficients-1`` indexes the irreducible representations of
    SO(3), ``lambda_l ∝ (1/(2l+1)) int_0^pi g(theta/ell) sin((2l+1) theta/2) sin(theta/2) dtheta``;
    for ``"quaternion"`` it indexes the zonal harmonics of S^3 (Chebyshev U_n), with the
    great-circle angle ``alpha = d/2``. The kernel is positive definite iff all are >= 0.
    """
    if metric == "so3":
        x = np.linspace(0.0, np.pi, n_grid)
        f = profile(form, nu, x / lengthscale) * np.sin(x / 2)
        c = np.array([np.trapezoid(f * np.sin((2 * l + 1) * x / 2), x) / (2 * l + 1) for l in range(n_coefficients)])
    elif metric == "quaternion":
        a = np.linspace(0.0, np.pi, n_grid)
        f = profile(form, nu, 2 * a / lengthscale) * np.sin(a)
        c = np.array([np.trapezoid(f * np.sin((n + 1) * a), a) / (n + 1) for n in range(n_coefficients)])
    else:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    return c / c[0]


def _quat(r: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(w (n,), v (n, 3)) of axis-angle rows r (n, 3)."""
    theta = torch.linalg.norm(r, dim=-1)
    small = theta < 1e-6
    s = torch.where(small, 0.5 - theta**2 / 48.0, torch.sin(0.5 * theta) / torch.where(small, 1.0, theta))
    return torch.cos(0.5 * theta), r * s[:, None]


def _canonical(r: torch.Tensor) -> torch.Tensor:
    from lfdkit.lie.so3 import canonical_axis_angle

    return torch.as_tensor(canonical_axis_angle(r.detach().numpy()), dtype=r.dtype)


def rotation_distance(A: torch.Tensor, B: torch.Tensor, metric: str = "so3") -> torch.Tensor:
    """Pairwise rotation distance (n1, n2) between axis-angle rows A (n1, 3), B (n2, 3)."""
    if metric == "quaternion":
        A, B = _canonical(A), _canonical(B)
    w1, v1 = _quat(A)
    w2, v2 = _quat(B)
    dot = w1[:, None] * w2[None, :] + v1 @ v2.T
    vec = (w1[:, None, None] * v2[None, :, :] - w2[None, :, None] * v1[:, None, :]
           - torch.linalg.cross(v1[:, None, :].expand(-1, B.shape[0], -1), v2[None, :, :].expand(A.shape[0], -1, -1)))
    s = torch.linalg.norm(vec, dim=-1)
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
        lengthscale: positive, in radians for the rotation part (see the module docstring for the
            range where the kernel is positive definite; its default upper bound keeps it there).
            ``None`` (default): :data:`DEFAULT_LENGTHSCALE` clipped into the lengthscale bounds
            (1 % inside them), e.g. ``0.4 sqrt(0.1) / 1.01 = 0.125`` for SE with
            ``rho = (0.1, 0.9)``. A given value outside the bounds is a ``ValueError``.
        variance: signal variance.
        rho: (rotation, translation) weights >= 0 summing to 1, not optimised (6.31).
        metric: ``"so3"`` (geodesic of SO(3)) or ``"quaternion"`` ((6.30) as printed).
        active_dims: the 6 (or 3) pose columns.
    """

    type_name = "se3"
    input_type = "se3"

    def __init__(self, form: str = "se", nu: float = 2.5, lengthscale: float | Parameter | None = None,
                 variance: float | Parameter = 1.0, rho: Sequence[float] = (0.5, 0.5),
                 metric: str = "so3", active_dims: Sequence[int] | None = None, **hp: Any):
        if form not in FORMS:
            raise ValueError(f"se3 form must be one of {FORMS}, got {form!r}")
        if float(nu) not in (0.5, 1.5, 2.5):
            raise ValueError(f"se3 nu must be 0.5, 1.5 or 2.5, got {nu!r}")
        if metric not in METRICS:
            raise ValueError(f"se3 metric must be one of {METRICS}, got {metric!r}")
        self.form, self.nu, self.metric = form, float(nu), metric
        self.rho = _rho(rho)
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
                             f"{self.default_upper_bound():.3g} keeps the kernel positive definite; "
                             f"set bounds.lengthscale to go above it)") from None
        self._add_parameter("variance", variance)
        self._warned = False

    # ------------------------------------------------------------- validity
    @property
    def pd_limit(self) -> float:
        """Largest rotation lengthscale (radians) for which this profile and metric are PD."""
        return PD_LENGTHSCALE_LIMIT[(self.metric, "se" if self.form == "se" else self.nu)]

    def default_upper_bound(self) -> float:
        """``pd_limit * sqrt(rho1)``: the largest lengthscale keeping the kernel PD."""
        r1 = self.rho[0]
        return DEFAULT_BOUNDS[1] if r1 == 0 or math.isinf(self.pd_limit) else self.pd_limit * math.sqrt(r1)

    @property
    def effective_rotation_lengthscale(self) -> float:
        """``lengthscale / sqrt(rho1)`` (inf when rho1 = 0)."""
        ls = float(self.lengthscale.numpy())
        return math.inf if self.rho[0] == 0 else ls / math.sqrt(self.rho[0])

    @property
    def is_positive_definite(self) -> bool:
        """Whether the current lengthscale is within the positive-definite range."""
        return self.effective_rotation_lengthscale <= self.pd_limit * (1 + 1e-9)

    @property
    def pd_hint(self) -> str | None:
        """Advice for a failing Cholesky, or None while the kernel is positive definite."""
        if self.is_positive_definite:
            return None
        name = "SE" if self.form == "se" else f"Matérn {self.nu}"
        return (f"the se3 kernel ({name}, metric {self.metric}) is positive definite only for rotation "
                f"lengthscales <= {self.pd_limit} rad, but lengthscale / sqrt(rho1) = "
                f"{self.effective_rotation_lengthscale:.3g}: use lengthscale <= {self.default_upper_bound():.3g} "
                f"(its default upper bound), a larger rho1, or metric: quaternion")

    # ---------------------------------------------------------------- maths
    def distance(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        """Pose distance (6.31), (n1, n2); for 3 columns ``sqrt(rho1) d_geo``."""
        _check_columns(X1, "se3")
        dg = rotation_distance(X1[:, :3], X2[:, :3], self.metric)
        if X1.shape[1] == 3:
            return math.sqrt(self.rho[0]) * dg
        dv2 = torch.cdist(X1[:, 3:], X2[:, 3:], compute_mode="donot_use_mm_for_euclid_dist") ** 2
        return torch.sqrt(torch.clamp(self.rho[0] * dg * dg + self.rho[1] * dv2, min=0.0))

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        if not self._warned and X1 is X2 and not self.is_positive_definite:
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
        return out


class SE3Dot(Kernel):
    """Dot-product kernel (6.29) on canonical poses: ``bias + variance * (rho1 <r, r'> + rho2 <v, v'>)``.

    The rotation vectors are first mapped to ``B~pi(0)`` (6.27), so that each rotation has one
    representative. Args as :class:`lfdkit.gp.kernels.linear.Linear`, plus ``rho``.
    """

    type_name = "se3_dot"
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


__all__ = ["DEFAULT_LENGTHSCALE", "NotPositiveDefiniteWarning", "PD_LENGTHSCALE_LIMIT", "SE3Dot", "SE3Stationary",
           "pd_hints", "profile", "rotation_distance", "so3_spectrum"]
