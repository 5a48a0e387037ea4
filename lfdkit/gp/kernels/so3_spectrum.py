"""Spectra of rotation kernels ``f(d(R, R'))`` on SO(3), with a bound on the infinite tail.

Used to decide, for the kernels of :mod:`lfdkit.gp.kernels.se3`, whether a profile ``g`` of a
rotation distance is positive definite (thesis 6.1.3 uses them without this check).

Character expansion (Peter-Weyl / Bochner on a compact group). A class function ``f(theta)``
of the relative angle ``theta in [0, pi]`` is ``f = sum_l a_l chi_l`` with the characters
``chi_l(theta) = sin((2l+1) theta/2) / sin(theta/2)`` and, since
``sin((2l+1) theta/2) sin(theta/2) = (cos(l theta) - cos((l+1) theta)) / 2``,

    a_l ∝ I_l = (C_l - C_{l+1}) / 2,        C_k = int_0^pi h(x) cos(k x) dx,        (1)

with ``h = f``. The kernel is positive definite iff every ``a_l >= 0``; the eigenvalues of its
integral operator are ``lambda_l = a_l / (2l+1)``, and :func:`so3_spectrum` returns
``lambda_l / lambda_0``. For ``metric="quaternion"`` ((6.30), a zonal function of the angle
``alpha = d / 2`` on the sphere S^3) the same holds with ``h(alpha) = g(2 alpha / ell)``,
Chebyshev ``U_n`` and ``I_n = (C_n - C_{n+2}) / 2``, ``lambda_n = I_n / (n + 1)``.

Tail. Integrating ``C_k`` by parts 2J times (``h`` is smooth on the closed interval ``[0, pi]``
for every profile here),

    C_k = sum_{j<J} (-1)^j T_{2j+1}(k) / k^(2j+2) + R_k,   T_m(k) = (-1)^k h^(m)(pi) - h^(m)(0),
    |R_k| <= int_0^pi |h^(2J)| dx / k^(2J).                                           (2)

With ``J = 1`` and (1): ``I_l ~ 4 h'(pi) (-1)^l / (2l+1)^2 - 8 h'(0) / (2l+1)^3``. So a
profile with ``h'(pi) != 0`` has coefficients of alternating sign for large ``l``: *no*
stationary profile with ``g' < 0`` (SE or any Matérn) of the SO(3) geodesic ``d = theta`` is
positive definite, at any lengthscale; on the quaternion metric ``h'(0) = 0`` makes SE and
Matérn 3/2, 5/2 indefinite the same way, and only Matérn 1/2 survives (``|h'(0)| > |h'(pi)|``).
The chordal distance ``2 sin(theta / 2)`` has ``h'(pi) = 0``; its kernels are positive definite
for every lengthscale by Schoenberg's theorem (see :mod:`lfdkit.gp.kernels.se3`).

:func:`spectrum_bounds` evaluates (1) for ``l < N`` by composite Gauss-Legendre quadrature
(with an error estimate from a second, finer rule) and (2) with ``J = 4`` (3 for the chordal
metric) for every ``l >= N``,
which gives a lower bound of the whole infinite spectrum and, where it exists, a certified
negative coefficient (a witness that the kernel is not positive definite).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numpy.polynomial.legendre import leggauss

METRICS = ("chordal", "so3", "quaternion")
#: Gauss-Legendre nodes per panel of the composite rule.
_NODES = 32
#: Terms J of the expansion (2) per metric (8 autograd derivatives of the composite chordal
#: profile are slow: 3 there, whose kernels are positive definite by Schoenberg's theorem anyway).
_TERMS = {"so3": 4, "quaternion": 4, "chordal": 3}


def profile(form: str, nu: float, r: torch.Tensor | np.ndarray) -> torch.Tensor | np.ndarray:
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


def _h(form: str, nu: float, lengthscale: float, metric: str, x):  # type: ignore[no-untyped-def]
    """``h(x)`` of (1): the profile as a function of the angle ``x`` (theta, or alpha on S^3)."""
    lib = torch if isinstance(x, torch.Tensor) else np
    if metric == "so3":
        r = x / lengthscale
    elif metric == "chordal":
        r = 2.0 * lib.sin(0.5 * x) / lengthscale
    elif metric == "quaternion":
        r = 2.0 * x / lengthscale
    else:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    return profile(form, nu, r)


def _sine_products(h: np.ndarray, x: np.ndarray, w: np.ndarray, metric: str, n: int) -> tuple[np.ndarray, float]:
    """``I_l = sum_j w_j h(x_j) S_l(x_j)``, l < n, with ``S_l = (cos(l x) - cos((l+s) x)) / 2`` written as
    the product of sines ``sin((2l+1) x/2) sin(x/2)`` (SO(3)) or ``sin((n+1) x) sin(x)`` (S^3), which
    does not cancel near x = 0; and ``sum_j |w_j h(x_j) sin(.)|``, the scale of the rounding error."""
    if metric == "quaternion":
        freq, fx = np.arange(n) + 1.0, h * w * np.sin(x)
    else:
        freq, fx = np.arange(n) + 0.5, h * w * np.sin(0.5 * x)
    out = np.empty(n)
    for start in range(0, n, 512):
        k = np.arange(start, min(n, start + 512))
        out[k] = np.sin(np.outer(freq[k], x)) @ fx
    return out, float(np.sum(np.abs(fx)))


def _rule(panels: int) -> tuple[np.ndarray, np.ndarray]:
    t, w = leggauss(_NODES)
    edges = np.linspace(0.0, np.pi, panels + 1)
    a, b = edges[:-1, None], edges[1:, None]
    return ((b - a) / 2 * t + (a + b) / 2).ravel(), ((b - a) / 2 * w).ravel()


def _pairs(metric: str, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index shift of the second cosine in I_n, multiplicity m_n): (1, 2n+1) on SO(3), (2, n+1) on S^3."""
    return (np.full_like(n, 2), n + 1) if metric == "quaternion" else (np.full_like(n, 1), 2 * n + 1)


def _coefficients(form: str, nu: float, lengthscale: float, metric: str, n: int,
                  panels: int) -> tuple[np.ndarray, np.ndarray]:
    """(I_0..I_{n-1} of (1), a bound on their absolute error) by the composite rule, the error
    estimated from a second rule with 1.5 times the panels, plus rounding."""
    x, w = _rule(panels)
    x2, w2 = _rule(int(panels * 1.5) + 1)
    I1, _ = _sine_products(_h(form, nu, lengthscale, metric, x), x, w, metric, n)
    I, mass = _sine_products(_h(form, nu, lengthscale, metric, x2), x2, w2, metric, n)
    return I, np.abs(I - I1) + 16 * np.finfo(float).eps * mass


def so3_spectrum(form: str = "se", lengthscale: float = 1.0, nu: float = 2.5, metric: str = "so3",
                 n_coefficients: int = 400, panels: int | None = None) -> np.ndarray:
    """``lambda_l / lambda_0``, ``l < n_coefficients``, of ``g(d / lengthscale)`` (module docstring).

    Args:
        form: ``"se"`` or ``"matern"``; nu: Matérn smoothness 0.5, 1.5, 2.5.
        lengthscale: radians (of the rotation distance ``d``).
        metric: ``"so3"`` (geodesic angle), ``"chordal"`` (``2 sin(theta/2)``) or ``"quaternion"`` (6.30).
        panels: panels of the composite Gauss-Legendre rule (default: enough for the highest ``l``).

    Only finitely many coefficients (the 80 used before issue 9 missed Matérn's first negative ones, at
    l = 80-96): use :func:`spectrum_bounds` for a statement about all of them.
    """
    I, _ = _coefficients(form, nu, lengthscale, metric, n_coefficients, panels or _default_panels(n_coefficients))
    _, m = _pairs(metric, np.arange(n_coefficients))
    lam = I / m
    return lam / lam[0]


def _default_panels(n: int) -> int:
    return max(48, n // 6)


def _endpoint_derivatives(form: str, nu: float, lengthscale: float, metric: str, terms: int,
                          n_grid: int = 20001) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(h^(m)(0), h^(m)(pi), their rounding errors at 0 and pi, for m = 0..2J; int_0^pi |h^(2J)|),
    by autograd in float64. On ``so3`` and ``quaternion`` ``h(x) = g(c x)`` is evaluated to a
    relative error (taken as 1e-12); the chordal profile goes through ``sin(x / 2)``, whose
    rounding is absolute (``cos(pi / 2) = 6e-17`` makes ``h'(pi)`` 1e-17, not 0): 64 eps max |h^(m)|."""
    x = torch.linspace(0.0, math.pi, n_grid, dtype=torch.float64, requires_grad=True)
    y = _h(form, nu, lengthscale, metric, x)
    derivs = [y.detach()]
    for _ in range(2 * terms):
        (y,) = torch.autograd.grad(y.sum(), x, create_graph=True)
        derivs.append(y.detach())
    D = torch.stack(derivs).numpy()
    top = np.abs(D[-1])
    # trapezoid of |h^(2J)| on the grid, times a margin for its kinks at sign changes
    integral = float(np.sum(0.5 * (top[1:] + top[:-1])) * (math.pi / (n_grid - 1))) * 1.01
    if metric == "chordal":
        tol0 = tolpi = 64 * np.finfo(float).eps * np.abs(D).max(axis=1)
    else:
        tol0, tolpi = 1e-12 * np.abs(D[:, 0]), 1e-12 * np.abs(D[:, -1])
    return D[:, 0], D[:, -1], np.stack([tol0, tolpi]), integral


def _tail(d0: np.ndarray, dpi: np.ndarray, tol: np.ndarray, integral: float, l: np.ndarray,
          shift: np.ndarray, terms: int) -> tuple[np.ndarray, np.ndarray]:
    """(the expansion (2) of ``I_l = (C_l - C_{l+shift}) / 2``, a bound on its error), integers l >= 1.

    The error is the remainder of (2) for both cosines plus the rounding ``tol`` (2, 2J+1: at 0,
    at pi) of the endpoint derivatives, propagated through the (linear) expansion.
    """
    a, b = l.astype(float), (l + shift).astype(float)
    sa, sb = np.where(l % 2 == 0, 1.0, -1.0), np.where((l + shift) % 2 == 0, 1.0, -1.0)
    main = np.zeros_like(a)
    err = 0.5 * integral * (a ** -(2 * terms) + b ** -(2 * terms))
    for j in range(terms):
        m, p = 2 * j + 1, 2 * j + 2
        c_pi = 0.5 * (-1) ** j * (sa / a**p - sb / b**p)  # coefficient of h^(m)(pi) in I_l
        c_0 = -0.5 * (-1) ** j * (1 / a**p - 1 / b**p)  # coefficient of h^(m)(0)
        main += c_pi * dpi[m] + c_0 * d0[m]
        err += tol[1, m] * np.abs(c_pi) + tol[0, m] * np.abs(c_0)
    return main, err


@dataclass(frozen=True)
class SpectrumBounds:
    """What :func:`spectrum_bounds` proves about ``lambda_l / lambda_0`` for *every* ``l``.

    Attributes:
        coefficients: ``lambda_l / lambda_0`` for ``l < n`` (quadrature).
        errors: their absolute error bounds.
        lower: a lower bound of ``inf_l lambda_l / lambda_0`` over all ``l >= 0``.
        witness: the first ``l`` found whose coefficient is certainly negative (upper bound < 0),
            or None (checked: every ``l < n``, then the ``l`` of the tail grid).
        witness_upper: the upper bound of that coefficient (relative), or None.
    """

    coefficients: np.ndarray
    errors: np.ndarray
    lower: float
    witness: int | None
    witness_upper: float | None


def spectrum_bounds(form: str = "se", lengthscale: float = 1.0, nu: float = 2.5, metric: str = "so3",
                    n_coefficients: int | None = None, tail_to: int = 10**12) -> SpectrumBounds:
    """Bounds on the whole spectrum of ``g(d / lengthscale)``: quadrature for ``l < n_coefficients``
    and the expansion (2) (``J = 4``; 3 for ``chordal``) for ``l >= n_coefficients`` (module docstring).

    ``n_coefficients`` defaults to ``max(400, 100 / lengthscale)``. The tail is checked on every
    ``l`` up to ``n_coefficients + 4000`` and then on a geometric grid up to ``tail_to``; beyond
    the first few terms both the expansion (~ l^-2 or l^-3) and its remainder (l^-2J) are
    monotone in ``l`` within each parity, so the grid bounds them.
    """
    # the remainder of (2) scales like lengthscale^-(2J-1) / l^(2J+1): more terms for short lengthscales
    scale = lengthscale / 2 if metric == "quaternion" else lengthscale
    n = n_coefficients or max(400, math.ceil(100 / scale))
    I, err = _coefficients(form, nu, lengthscale, metric, n, _default_panels(n))
    _, m = _pairs(metric, np.arange(n))
    norm = I[0]  # lambda_0 = I_0 / 1
    if not norm > 0:
        raise ValueError(f"lambda_0 = {norm} is not positive")
    coef, cerr = I / m / norm, err / m / norm
    terms = _TERMS[metric]
    d0, dpi, tol, integral = _endpoint_derivatives(form, nu, lengthscale, metric, terms)
    dense = np.arange(n, n + 4000, dtype=np.int64)
    sparse = np.unique(np.geomspace(n + 4000, tail_to, 2000).astype(np.int64))
    l = np.concatenate([dense, sparse, sparse + 1])
    shift, mult = _pairs(metric, l)
    main, rem = _tail(d0, dpi, tol, integral, l, shift, terms)
    main, rem = main / mult / norm, rem / mult / norm
    lower = float(min(np.min(coef - cerr), np.min(main - rem)))
    upper_low = coef + cerr
    witness, witness_upper = None, None
    neg = np.flatnonzero(upper_low < 0)
    if neg.size:
        witness, witness_upper = int(neg[0]), float(upper_low[neg[0]])
    else:
        neg = np.flatnonzero(main + rem < 0)
        if neg.size:
            witness, witness_upper = int(l[neg[0]]), float((main + rem)[neg[0]])
    return SpectrumBounds(coef, cerr, lower, witness, witness_upper)


__all__ = ["METRICS", "SpectrumBounds", "profile", "so3_spectrum", "spectrum_bounds"]
