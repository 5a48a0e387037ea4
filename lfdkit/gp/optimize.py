"""Maximise a differentiable objective (the log marginal likelihood, thesis 3.61-3.62) over
hyperparameters with scipy's L-BFGS-B on their unconstrained (raw) vector.

Gradients come from torch autograd. Bounds on the positive values become box constraints on
the raw vector (see :mod:`lfdkit.gp.params`). Multi-start: the first start is the current
values; each restart perturbs the raw vector of the first start by N(0, ``spread``^2) per entry
(``spread`` = 1.5 means about a factor 4.5 for the default exp transform), drawn from a seeded
generator, and clipped to the bounds. The best end point is kept and written back.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import scipy.optimize
import torch

from lfdkit.errors import NumericalError
from lfdkit.gp.kernels.base import set_unconstrained
from lfdkit.gp.linalg import JitterWarning
from lfdkit.gp.params import Parameter

_PENALTY = 1e25


@dataclass
class OptimResult:
    """Convergence information for the report (JSON-ready via :meth:`to_dict`).

    Attributes:
        success: the best start converged (scipy ``success``).
        nit: iterations of the best start; nfev: objective evaluations over all starts.
        lml: best objective value: the log marginal likelihood plus the log prior of the
            hyperparameters when they have priors (``ExactGP.objective``), i.e. then the log
            posterior up to a constant; the policies report the two apart
            (:func:`lfdkit.policies.gp.convergence_info`).
        message: scipy's message for the best start.
        starts: number of starts; lml_starts: final objective of each start.
        n_failed: evaluations where the matrix was not positive definite (penalised).
    """

    success: bool
    nit: int
    nfev: int
    lml: float
    message: str
    starts: int
    lml_starts: list[float] = field(default_factory=list)
    n_failed: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def combine_results(results: Sequence[OptimResult], best: int) -> OptimResult:
    """One :class:`OptimResult` for several :func:`maximize` runs of the same objective from
    different starts, of which ``results[best]`` is kept: its convergence (``success``, ``nit``,
    ``lml``, ``message``), the starts, evaluations and failures of all."""
    chosen = results[best]
    return OptimResult(
        success=chosen.success,
        nit=chosen.nit,
        nfev=sum(r.nfev for r in results),
        lml=chosen.lml,
        message=chosen.message,
        starts=sum(r.starts for r in results),
        lml_starts=[v for r in results for v in r.lml_starts],
        n_failed=sum(r.n_failed for r in results),
    )


#: How close (in the raw, unconstrained coordinate: log of the value for the exp transform, i.e.
#: relatively) a hyperparameter must be to a bound to count as sitting at it.
AT_BOUND_TOL = 1e-4


def bound_hits(named: Iterable[tuple[str, Parameter]], tol: float = AT_BOUND_TOL) -> list[dict[str, Any]]:
    """The free hyperparameters whose value sits at one of their bounds, JSON-ready.

    L-BFGS-B stops at a bound when the objective still improves beyond it; it reports
    ``success`` all the same. A hyperparameter there is set by its bound, not by the data: the
    data cannot identify it (e.g. redundant scales in a product kernel), or the bound is too tight.

    Args:
        named: ``(name, Parameter)`` pairs (fixed ones are skipped: their value is given).
        tol: distance in the raw coordinate that counts as "at" the bound (:data:`AT_BOUND_TOL`).

    Returns:
        one ``{"parameter": name (with ``[k]`` for an entry of a vector), "value", "bound":
        "lower" | "upper", "limit": the bound's value}`` per entry at a bound.
    """
    hits: list[dict[str, Any]] = []
    for name, p in named:
        if p.fixed:
            continue
        raw, values = p.get_raw(), p.numpy().reshape(-1)
        (rlo, rhi), = set(p.raw_bounds())
        for k in range(p.size):
            label = name if p.size == 1 else f"{name}[{k}]"
            for side, rb, limit in (("lower", rlo, p.bounds[0]), ("upper", rhi, p.bounds[1])):
                if rb is not None and abs(raw[k] - rb) <= tol * max(1.0, abs(rb)):
                    hits.append({"parameter": label, "value": float(values[k]), "bound": side, "limit": float(limit)})
    return hits


def _raw_bounds(params: Sequence[Parameter]) -> list[tuple[float | None, float | None]]:
    return [b for p in params for b in p.raw_bounds()]


def maximize(
    objective: Callable[[], torch.Tensor],
    params: Sequence[Parameter],
    *,
    restarts: int = 0,
    seed: int | np.random.Generator | None = 0,
    maxiter: int = 200,
    spread: float = 1.5,
    value_and_grad: Callable[[], tuple[float, np.ndarray] | None] | None = None,
) -> OptimResult:
    """Maximise ``objective()`` over the raw values of ``params`` (free parameters only).

    Args:
        objective: closure computing the scalar objective from the parameters' current values.
        params: the free parameters (each ``raw`` requires grad).
        restarts: extra random starts besides the current values.
        seed: seed or generator of the restarts.
        maxiter: L-BFGS-B iteration limit per start.
        spread: standard deviation of the restart perturbation of the raw vector.
        value_and_grad: optional closure giving ``objective()``'s value and its gradient in the
            raw vector (numpy) without autograd, e.g. :meth:`lfdkit.gp.exact.ExactGP.value_and_grad`;
            where it returns ``None`` the evaluation uses ``objective`` and autograd.

    Returns:
        :class:`OptimResult`; the parameters hold the best values found.
    """
    params = list(params)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if not params:
        with torch.no_grad():
            val = float(objective())
        return OptimResult(True, 0, 1, val, "no free parameters", 0, [val])
    raws = [p.raw for p in params]
    theta0 = np.concatenate([p.get_raw() for p in params])
    bounds = _raw_bounds(params)
    lo = np.array([-np.inf if b[0] is None else b[0] for b in bounds])
    hi = np.array([np.inf if b[1] is None else b[1] for b in bounds])
    counters = {"nfev": 0, "failed": 0}

    def fun(theta: np.ndarray) -> tuple[float, np.ndarray]:
        counters["nfev"] += 1
        set_unconstrained(params, theta)
        if value_and_grad is not None:
            try:
                fast = value_and_grad()
            except NumericalError:
                fast = None
            if fast is not None and np.isfinite(fast[0]) and np.all(np.isfinite(fast[1])):
                return -float(fast[0]), -np.asarray(fast[1], dtype=np.float64)
        try:
            val = objective()
            grads = torch.autograd.grad(val, raws, allow_unused=True)
        except NumericalError:
            counters["failed"] += 1
            return _PENALTY, np.zeros_like(theta)
        g = np.concatenate(
            [np.zeros(r.numel()) if gr is None else gr.detach().numpy().reshape(-1) for r, gr in zip(raws, grads)]
        )
        v = float(val.detach())
        if not np.isfinite(v) or not np.all(np.isfinite(g)):
            counters["failed"] += 1
            return _PENALTY, np.zeros_like(theta)
        return -v, -g

    starts = [np.clip(theta0, lo, hi)]
    for _ in range(int(restarts)):
        starts.append(np.clip(theta0 + rng.normal(0.0, spread, size=theta0.shape), lo, hi))

    best = None
    lml_starts: list[float] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", JitterWarning)
        for x0 in starts:
            res = scipy.optimize.minimize(
                fun, x0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": int(maxiter)}
            )
            lml_starts.append(float(-res.fun))
            if best is None or res.fun < best.fun:
                best = res
    assert best is not None
    set_unconstrained(params, best.x)
    if best.fun >= _PENALTY:
        raise NumericalError(
            "hyperparameter optimisation failed: the covariance matrix was not positive definite at "
            "every point tried; increase the noise or change the starting values"
        )
    return OptimResult(
        success=bool(best.success),
        nit=int(best.nit),
        nfev=counters["nfev"],
        lml=float(-best.fun),
        message=str(best.message),
        starts=len(starts),
        lml_starts=lml_starts,
        n_failed=counters["failed"],
    )
