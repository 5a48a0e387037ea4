"""Stationary kernels on the scaled Euclidean distance: SE, Matérn, rational quadratic.

All take ``lengthscale`` (one positive number, or one per input dimension: ARD) and
``variance`` (the signal variance sigma_f^2, in output units squared). With the scaled
distance r = || (x - x') / lengthscale || they are

- SE, thesis (3.42):               k = variance * exp(-r^2 / 2)
- Matérn nu=1/2:                   k = variance * exp(-r)
- Matérn nu=3/2:                   k = variance * (1 + sqrt(3) r) exp(-sqrt(3) r)
- Matérn nu=5/2, thesis (3.44):    k = variance * (1 + sqrt(5) r + 5 r^2 / 3) exp(-sqrt(5) r)
- rational quadratic, (3.45):      k = variance * (1 + r^2 / (2 alpha))^(-alpha)

These are the same parametrisations as scikit-learn's ``ConstantKernel * RBF``,
``ConstantKernel * Matern`` and ``ConstantKernel * RationalQuadratic``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Sequence

import numpy as np
import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter


class Stationary(Kernel):
    """Base of kernels k = variance * g(r) with r the lengthscale-scaled distance, g(0) = 1.

    Args:
        lengthscale: positive, scalar or one per input dimension (input units).
        variance: positive signal variance (output units squared).
        active_dims, fixed, bounds, priors, transform: see :class:`Kernel`.
    """

    scale_parameters = ("variance",)

    def __init__(
        self,
        lengthscale: float | Sequence[float] | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("lengthscale", lengthscale)
        self._add_parameter("variance", variance)

    def _scaled(self, X: torch.Tensor) -> torch.Tensor:
        ls = self.lengthscale.value
        if ls.ndim == 1 and ls.shape[0] != X.shape[1]:
            raise ValueError(
                f"{type(self).__name__} has {ls.shape[0]} lengthscales but the inputs have {X.shape[1]} columns"
            )
        return X / ls

    def distance(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        """Scaled Euclidean distance r, shape (n1, n2), computed from differences (exact at 0)."""
        return torch.cdist(self._scaled(X1), self._scaled(X2), compute_mode="donot_use_mm_for_euclid_dist")

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])

    # ------------------------------------------------ analytic gradient (numpy)
    #: Whether :meth:`gram_raw_grads` holds for this class (its ``forward`` is variance * g(r)
    #: with its :meth:`_profile`); only read from the class's own namespace, never inherited.
    analytic_profile: ClassVar[bool] = False

    def supports_gram_raw_grads(self) -> bool:
        """True when :meth:`gram_raw_grads` computes exactly what ``forward`` does."""
        # declared by the class itself: a subclass (which may override forward) must declare it anew
        return bool(type(self).__dict__.get("analytic_profile", False)) \
            and set(self._params) == {"lengthscale", "variance"}

    def _profile(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g(r) and h(r) = -g'(r) / r (finite at r = 0 where g is smooth there), numpy."""
        raise NotImplementedError

    def gram_raw_grads(self, sq: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """K (n, n) and dK / d raw for each free raw entry, in :meth:`parameters` order.

        Args:
            sq: (d, n, n) squared differences of the inputs per column this kernel sees
                (fixed over an optimisation: :class:`lfdkit.gp.fastlml.LMLCache`).

        With r^2 = sum_k sq_k / l_k^2 and k = v g(r): dk/dv = g, dk/dl_k = v h(r) sq_k / l_k^3
        (h = -g'(r)/r; a scalar lengthscale: dk/dl = v h(r) r^2 / l), each times the transform's
        d value / d raw (:func:`lfdkit.gp.fastlml.raw_derivative`).
        """
        from lfdkit.gp.fastlml import raw_derivative

        ls_p, var_p = self._params["lengthscale"], self._params["variance"]
        ls = ls_p.raw.detach().numpy()
        ls = raw_derivative(ls, "exp") if ls_p.transform == "exp" else np.logaddexp(0.0, ls)
        v_raw = var_p.raw.detach().numpy()
        v = float(np.exp(v_raw) if var_p.transform == "exp" else np.logaddexp(0.0, v_raw))
        ls = np.asarray(ls, dtype=np.float64).reshape(-1)
        if ls.size != 1 and ls.size != sq.shape[0]:
            raise ValueError(
                f"{type(self).__name__} has {ls.size} lengthscales but the inputs have {sq.shape[0]} columns"
            )
        w = 1.0 / (ls * ls)
        r2 = np.tensordot(w, sq, axes=1) if ls.size > 1 else sq.sum(0) * w[0]
        r = np.sqrt(r2)
        g, h = self._profile(r)
        K = v * g
        grads: list[np.ndarray] = []
        if not ls_p.fixed:
            dl = raw_derivative(ls_p.raw.detach().numpy().reshape(-1), ls_p.transform)
            vh = v * h
            if ls.size == 1:
                grads.append(vh * r2 * (dl[0] / ls[0]))
            else:
                grads += [vh * sq[k] * (w[k] * dl[k] / ls[k]) for k in range(ls.size)]
        if not var_p.fixed:
            grads.append(g * float(raw_derivative(v_raw.reshape(-1), var_p.transform)[0]))
        return K, grads


class SE(Stationary):
    """Squared exponential (RBF) kernel, thesis (3.42)."""

    type_name = "se"
    analytic_profile = True

    def _profile(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.exp(-0.5 * r * r)
        return g, g

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = self.distance(X1, X2)
        return self.variance.value * torch.exp(-0.5 * r * r)


class Matern(Stationary):
    """Matérn kernel for nu in {0.5, 1.5, 2.5}, thesis (3.43)-(3.44)."""

    type_name = "matern"

    def __init__(
        self,
        nu: float = 2.5,
        lengthscale: float | Sequence[float] | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        if float(nu) not in (0.5, 1.5, 2.5):
            raise ValueError(f"Matern nu must be 0.5, 1.5 or 2.5, got {nu!r}")
        self.nu = float(nu)
        super().__init__(lengthscale=lengthscale, variance=variance, active_dims=active_dims, **hp)

    analytic_profile = True

    def spec_extra(self) -> dict[str, Any]:
        return {"nu": self.nu}

    def _profile(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.nu == 0.5:  # g = e^-r, -g'/r = e^-r / r (times sq_k: 0 where r = 0, g has a kink there)
            e = np.exp(-r)
            with np.errstate(divide="ignore", invalid="ignore"):
                return e, np.where(r > 0.0, e / np.where(r > 0.0, r, 1.0), 0.0)
        if self.nu == 1.5:
            s = math.sqrt(3.0) * r
            e = np.exp(-s)
            return (1.0 + s) * e, 3.0 * e
        s = math.sqrt(5.0) * r
        e = np.exp(-s)
        return (1.0 + s + s * s / 3.0) * e, (5.0 / 3.0) * (1.0 + s) * e

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = self.distance(X1, X2)
        if self.nu == 0.5:
            g = torch.exp(-r)
        elif self.nu == 1.5:
            s = math.sqrt(3.0) * r
            g = (1.0 + s) * torch.exp(-s)
        else:
            s = math.sqrt(5.0) * r
            g = (1.0 + s + s * s / 3.0) * torch.exp(-s)
        return self.variance.value * g


class RationalQuadratic(Stationary):
    """Rational quadratic kernel, thesis (3.45): a scale mixture of SE kernels.

    Args:
        alpha: positive shape parameter (large alpha tends to SE).
    """

    type_name = "rq"

    def __init__(
        self,
        lengthscale: float | Sequence[float] | Parameter = 1.0,
        alpha: float | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        super().__init__(lengthscale=lengthscale, variance=variance, active_dims=active_dims, **hp)
        self._add_parameter("alpha", alpha)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = self.distance(X1, X2)
        a = self.alpha.value
        return self.variance.value * torch.pow(1.0 + r * r / (2.0 * a), -a)
