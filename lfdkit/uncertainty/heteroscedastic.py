"""Most-likely heteroscedastic GP policy (thesis 6.2.1, Algorithm 4), with correlated noise.

Model (6.34)-(6.45): ``y = f(x) + r(x)``, ``f ~ GP(0, k)``, ``r ~ GP(0, k_r)`` independent, with
``k_r(x, x') = sigma_r(x) sigma_r(x') c(x, x')`` and ``z(x) = log sigma_r^2(x) ~ GP(m_z, k_z)``.
The policy is ``pi = f + r`` (6.40): its predictive covariance (6.41)-(6.42) is
``k** + k_r** - k*^T (K + K_r)^-1 k*``, i.e. the latent uncertainty of the mean plus the task
uncertainty. :meth:`HeteroscedasticGPPolicy.predict` returns both parts separately.

Fitting (Algorithm 4), per output, on the unique inputs ``x_i`` (``a_i`` replicates each):

1. a standard (homoscedastic) GP gives the predictive ``mu, Sigma`` at the training inputs;
2. the empirical log-variance (6.54), with the squared residual averaged over the replicates of
   each input before the logarithm: ``v_i = 1/2 (mean_j (y_ij - mu_i)^2 + Sigma_ii)``; with the
   SE correlation, at inputs with ``a_i >= 2`` replicates, the unbiased replicate variance
   ``sum_j (y_ij - ybar_i)^2 / (a_i - 1)`` instead (the fixed point of the former at
   ``mu = ybar``, without the feedback of the smoothed mean into the variance that made the
   iteration oscillate), minus the learnt white noise; ``z_i = log v_i - b_i`` removes the bias
   of the logarithm of a noisy variance estimate (``bias_correction``; see
   :func:`log_variance_moments`, ``nu_i = max(a_i - 1, 1)``);
3. a GP on ``z`` (constant prior mean ``mean(z)``, kernel ``k_z`` fitted by maximum likelihood,
   known noise variances ``Var(log v_i)``) gives ``mu_z, Sigma_z``; ``sigma_r^2 = exp(mu_z +
   Sigma_z / 2)``, the log-normal mean (6.56);
4. the heteroscedastic GP on the data with ``K_r = sigma_r sigma_r^T * c`` (white ``c``: the
   per-sample noise vector on the replication path of :class:`~lfdkit.policies.gp.GPPolicy`;
   SE ``c``: an exact GP with the full ``O(N^3)`` noise matrix, correlated within each
   demonstration; its kernel hyperparameters are fitted in the first iteration only);
5. repeat from 2 until the RMS change of the predictive mean at the training inputs is below
   ``tol_mean`` (relative to each output's std) and the RMS relative change of the predictive
   standard deviation below ``tol_cov``, or ``max_iter`` iterations.

Why the bias correction, and which bias (derivation; issue 9): (6.54) feeds the current
predictive variance ``sigma^2`` back into the estimate, ``v = 1/2 ((y - mu)^2 + sigma^2)``. With
a single sample, ``(y - mu)^2 ~ sigma_r^2 chi^2_1``. The textbook loop (``bias_correction=False``:
``z = log v``, one z per sample, a learnt homoscedastic noise on z) sets the next ``sigma^2`` to
about ``exp E[z]``, so it settles where ``sigma^2 = c sigma_r^2`` with

    c = exp E[log((chi^2_1 + c) / 2)]  ~= 0.655   (:func:`textbook_fixed_point`)

i.e. ``sigma_r^2`` 34% and ``sigma_r`` 19% low - not ``E[log chi^2_1] = -1.27`` (the bias of
``log (y - mu)^2`` alone, without the ``sigma^2`` term of 6.54). lfdkit subtracts
``b(nu) = E[log(1/2 (chi^2_nu / nu + 1))]`` (:func:`log_variance_moments`; ``b(1) = -0.160``),
the bias at ``sigma^2 = sigma_r^2``, which makes ``sigma_r^2`` itself the fixed point:
``exp(E[log((chi^2_nu / nu + c) / 2)] - b(nu)) = c`` at ``c = 1``.

Predictive distribution: ``"gaussian"`` — ``N(mu*, latent_var + sigma_r^2)`` (6.41);
``"student_t"`` — the task uncertainty ``sigma_r^2(x*)`` is itself estimated from a few
demonstrations, so ``r`` is a scale mixture: with ``sigma_r^2 ~ InvGamma(alpha, beta)`` matched to
the log-variance estimate (``E[log sigma^2] = mu_z``, ``Var[log sigma^2] = s_z^2``) the marginal of
``r`` is Student-t with ``2 alpha`` degrees of freedom and scale^2 ``beta / alpha``; ``s_z^2`` is
the z-GP's posterior variance plus the sampling variance of the log-variance estimate at the
nearest replicated input (``Var log(chi^2_nu / nu)``, ``nu = a - 1``), unless ``dof`` fixes the
degrees of freedom. The variance of the mean added to the squared scale is at least
``scale_r^2 / a`` where the nearest input has ``a >= 2`` replicates (the deviations of one
demonstration are correlated along the phase, so its mean is known no better than a mean of
``a`` draws: the classical t prediction interval ``s^2 (1 + 1/a)``). The prediction carries ``dof`` and ``scale`` and evaluates ``logpdf`` /
``interval`` exactly; ``var`` stays the Gaussian (6.41) variance.

These degrees of freedom rest on replicates: with one sample at an input (``nu = 1``) the
sampling variance is ``psi'(1/2) = pi^2 / 2`` and ``dof = 1``, a Cauchy 7 Gaussian standard
deviations wide at 95% (issue 9). So the Student-t (unless ``dof`` is fixed) is used only on a
replicated design, at least :data:`MIN_REPLICATED_FRACTION` of the samples at inputs with two or
more, and even then the Gaussian (``dof = inf``) at test inputs whose nearest training input
has one sample; otherwise the predictive is the Gaussian (6.41). ``fit_info["predictive"]``
says which, ``fit_info["predictive_reason"]`` why (:func:`predictive_choice`).

Units: as :class:`~lfdkit.policies.gp.GPPolicy` (``normalize_y``); ``sigma_r^2`` is in output
units squared.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.special as sp
import scipy.stats as st
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.linalg import cho_solve, logdet_from_cholesky, safe_cholesky, tri_solve
from lfdkit.gp.optimize import OptimResult, combine_results, maximize
from lfdkit.persist import saves_input_schema
from lfdkit.gp.params import DTYPE, Parameter
from lfdkit.gp.replication import find_replicates
from lfdkit.gp.threads import small_problem_threads
from lfdkit.gp.scaling import standardise_outputs
from lfdkit.policies.gp import GPPolicy, Prediction, fit_warnings, output_fit_info, summed_fit_info
from lfdkit.uncertainty.correlation import WhiteCorrelation

LOG_2PI = float(np.log(2.0 * np.pi))


# ---------------------------------------------------------------------------- statistics
@lru_cache(maxsize=256)
def log_variance_moments(nu: float) -> tuple[float, float]:
    """Mean and variance of ``log(1/2 (chi^2_nu / nu + 1))``, the log of estimate (6.54).

    At the fixed point of Algorithm 4 the predictive variance in (6.54) is about ``sigma_r^2`` and
    the replicate-averaged squared residual about ``sigma_r^2 chi^2_nu / nu``; so
    ``log v - mean`` is an unbiased estimate of ``log sigma_r^2`` with the returned variance.
    The mean is the bias correction ``b(nu)`` (``b(1) = -0.160``); with it, ``sigma_r^2`` is
    the fixed point of the loop, where without it the loop settles at ``0.655 sigma_r^2``
    (:func:`textbook_fixed_point`; derivation in the module docstring).
    """
    dist = st.chi2(nu)
    g = lambda x: np.log(0.5 * (x / nu + 1.0))  # noqa: E731
    m = float(dist.expect(g, epsabs=1e-10, limit=200))
    v = float(dist.expect(lambda x: (g(x) - m) ** 2, epsabs=1e-10, limit=200))
    return m, v


def textbook_fixed_point(nu: float = 1.0, tol: float = 1e-12) -> float:
    """Ratio ``c = sigma^2 / sigma_r^2`` where the uncorrected loop of (6.54) settles (derivation
    in the module docstring): the fixed point of ``c = exp E[log((chi^2_nu / nu + c) / 2)]``,
    about 0.655 for ``nu = 1`` (the textbook loop, one sample per z). The expectation by
    200-point generalised Gauss-Laguerre quadrature (``chi^2_nu = 2 t``, weight
    ``t^(nu/2 - 1) e^-t``; the integrand is smooth for ``c > 0``), then the iteration, which
    contracts (its slope ``E[c / (chi^2_nu / nu + c)]`` is below 1)."""
    t, w = sp.roots_genlaguerre(200, nu / 2 - 1)
    w = w / sp.gamma(nu / 2)
    c = 1.0
    for _ in range(500):
        c_new = math.exp(float(np.sum(w * np.log(0.5 * (2 * t / nu + c)))))
        if abs(c_new - c) < tol:
            return c_new
        c = c_new
    return c


def _sample_log_variance_moments(nu: float) -> tuple[float, float]:
    """Mean and variance of ``log(chi^2_nu / nu)``: ``psi(nu/2) - log(nu/2)``, ``psi'(nu/2)``."""
    return float(sp.digamma(nu / 2) - np.log(nu / 2)), float(sp.polygamma(1, nu / 2))


def inverse_trigamma(y: np.ndarray) -> np.ndarray:
    """``alpha`` with ``polygamma(1, alpha) = y`` (y > 0): Newton's method on ``log alpha``."""
    y = np.asarray(y, dtype=np.float64)
    a = np.where(y > 2.0, 1.0 / np.sqrt(np.maximum(y - np.pi ** 2 / 6, 1e-3)), 1.0 / y + 0.5)
    u = np.log(a)
    for _ in range(50):
        a = np.exp(u)
        step = (sp.polygamma(1, a) - y) / (sp.polygamma(2, a) * a)
        u = u - np.clip(step, -1.0, 1.0)
    return np.exp(u)


#: smallest share of the training samples at replicated inputs (>= 2 samples) for which the
#: Student-t predictive is used with degrees of freedom from the replicate counts
MIN_REPLICATED_FRACTION = 0.5


def predictive_choice(counts: np.ndarray, predictive: str, dof: float | None) -> tuple[str, str]:
    """Which predictive a fitted policy uses, ``"student_t"`` or ``"gaussian"``, and why.

    ``counts`` (n,) are the numbers of samples at the unique training inputs. The Student-t's
    degrees of freedom come from the replicate count ``a`` of the nearest training input
    (``Var log sigma^2 >= psi'((a - 1) / 2)``); with one sample (``nu = 1``) that is
    ``psi'(1/2) = pi^2 / 2`` and ``dof = 1``: a Cauchy, 7 Gaussian standard deviations wide at
    95%, on any unreplicated design (issue 9). So, unless ``dof`` fixes the degrees of freedom,
    the Student-t needs a replicated design: at least :data:`MIN_REPLICATED_FRACTION` of the
    samples at inputs with ``a >= 2``; otherwise the predictive is the Gaussian (6.41). Even on
    a replicated design, a test input whose nearest training input has one sample gets the
    Gaussian (``dof = inf``) there.
    """
    if predictive == "gaussian":
        return "gaussian", "predictive: gaussian (6.41) in the settings"
    if dof is not None:
        return "student_t", f"Student-t with the fixed dof = {dof:g}"
    counts = np.asarray(counts)
    N = int(counts.sum())
    frac = float(counts[counts >= 2].sum()) / max(N, 1)
    if frac == 0.0:
        return "gaussian", ("no replicated inputs (one sample at each of the training inputs): the Student-t "
                            "degrees of freedom come from replicate counts and cannot be estimated; "
                            "Gaussian (6.41)")
    if frac < MIN_REPLICATED_FRACTION:
        return "gaussian", (f"{frac:.0%} of the samples at replicated inputs (< {MIN_REPLICATED_FRACTION:.0%}): "
                            "too few replicates to estimate the Student-t degrees of freedom; Gaussian (6.41)")
    return "student_t", (f"{frac:.0%} of the samples at replicated inputs: Student-t, dof from the replicate "
                         "count of the nearest training input (Gaussian where that input has one sample)")


# ---------------------------------------------------------------------------- prediction
@dataclass
class HeteroscedasticPrediction(Prediction):
    """Predictive distribution of a heteroscedastic policy at n* inputs, m outputs.

    In addition to :class:`~lfdkit.policies.gp.Prediction` (``mean``, ``var`` = ``latent_var`` +
    ``noise_var``, ``cov`` ...; here ``noise_var`` is the task uncertainty sigma_r^2 (6.56) plus
    the fixed nugget):

    Attributes:
        task_var: (n*, m) task uncertainty sigma_r^2(x*) (log-normal mean, 6.56).
        log_task_var: (n*, m) mean of log sigma_r^2(x*), ``mu_z``.
        log_task_var_var: (n*, m) variance of log sigma_r^2(x*) used for the Student-t.
        dof: (n*, m) Student-t degrees of freedom (``inf``: Gaussian at that point), or ``None``
            for the Gaussian predictive (see :func:`predictive_choice`).
        scale: (n*, m) Student-t scale (std of the Gaussian part when ``dof`` is None).
    """

    task_var: np.ndarray | None = None
    log_task_var: np.ndarray | None = None
    log_task_var_var: np.ndarray | None = None
    dof: np.ndarray | None = None
    scale: np.ndarray | None = None

    def logpdf(self, Y: np.ndarray) -> np.ndarray:
        """(n*, m) log predictive density of observations Y (n*, m) (t or Gaussian, per point)."""
        Y = np.asarray(Y, dtype=np.float64).reshape(self.mean.shape)
        if self.dof is None:
            return st.norm.logpdf(Y, self.mean, np.sqrt(self.var))
        return st.t.logpdf(Y, self.dof, loc=self.mean, scale=self.scale)

    def interval(self, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
        """Central predictive interval (lower, upper), each (n*, m)."""
        q = 0.5 + level / 2
        half = (st.norm.ppf(q) * np.sqrt(self.var) if self.dof is None
                else st.t.ppf(q, self.dof) * self.scale)
        return self.mean - half, self.mean + half


# ---------------------------------------------------------------------------- model
class MostLikelyHeteroscedastic:
    """Configuration of the most-likely heteroscedastic GP (Algorithm 4); makes the policy.

    Args:
        correlation: ``c(x, x')``: :class:`WhiteCorrelation` (default) or :class:`SECorrelation`.
        kernel: kernel ``k_z`` of the log-variance GP (default: SE, lengthscale 0.2, variance 1,
            hyperparameters fitted).
        max_iter: maximum number of iterations of the loop (>= 1).
        tol_mean: tolerance on the RMS change of the mean (relative to the output std).
        tol_cov: tolerance on the RMS relative change of the predictive standard deviation.
        bias_correction: replicate-averaged, bias-corrected log-variance (see the module);
            ``False``: the textbook estimate.
        predictive: ``"student_t"`` or ``"gaussian"``; the Student-t falls back to the Gaussian
            on an unreplicated design (:func:`predictive_choice`, recorded in ``fit_info``).
        dof: fixed Student-t degrees of freedom (``None``: from the log-variance uncertainty).
        nugget: fixed white noise variance added to ``k_r`` with the white correlation
            (standardised units); with the SE correlation a white noise is learnt instead
            (initial value and bounds from the base policy's ``noise``).
        z_restarts: optimiser restarts of the log-variance GP.
    """

    def __init__(self, correlation: Any = None, kernel: Any = None, max_iter: int = 10,
                 tol_mean: float = 1e-3, tol_cov: float = 1e-2, bias_correction: bool = True,
                 predictive: str = "student_t", dof: float | None = None, nugget: float = 1e-6,
                 z_restarts: int = 1):
        from lfdkit.errors import SpecError

        def bad(name: str, want: str, value: Any) -> SpecError:
            return SpecError([f"uncertainty.{name}: must be {want}, got {value!r}"])

        def is_int(v: Any) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        def is_num(v: Any) -> bool:
            return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)

        if predictive not in ("student_t", "gaussian"):
            raise bad("predictive", "'student_t' or 'gaussian'", predictive)
        if not is_int(max_iter) or max_iter < 1:
            raise bad("max_iter", "an integer >= 1", max_iter)
        for name, v in (("tol_mean", tol_mean), ("tol_cov", tol_cov), ("nugget", nugget)):
            if not is_num(v) or not 0 < v < math.inf:
                raise bad(name, "a finite number > 0", v)
        # dof <= 0 (or NaN) gave NaN densities and intervals at every prediction
        if dof is not None and (not is_num(dof) or not 0 < dof < math.inf):
            raise bad("dof", "a finite number > 0 or None", dof)
        if not is_int(z_restarts) or z_restarts < 0:
            raise bad("z_restarts", "an integer >= 0", z_restarts)
        self.correlation = correlation if correlation is not None else WhiteCorrelation()
        self.kernel = kernel
        self.max_iter = int(max_iter)
        self.tol_mean = float(tol_mean)
        self.tol_cov = float(tol_cov)
        self.bias_correction = bool(bias_correction)
        self.predictive = predictive
        self.dof = None if dof is None else float(dof)
        self.nugget = float(nugget)
        self.z_restarts = int(z_restarts)

    def z_kernel(self) -> Any:
        if self.kernel is not None:
            return self.kernel.copy()
        from lfdkit.gp.kernels.stationary import SE

        return SE(lengthscale=0.2, variance=1.0)

    def make_policy(self, base: GPPolicy) -> "HeteroscedasticGPPolicy":
        return HeteroscedasticGPPolicy(base, self)

    def to_spec(self) -> dict:
        spec = {"type": "heteroscedastic", "correlation": self.correlation.to_spec(),
                "max_iter": self.max_iter, "tol_mean": self.tol_mean, "tol_cov": self.tol_cov,
                "bias_correction": self.bias_correction, "predictive": self.predictive,
                "dof": self.dof, "nugget": self.nugget, "z_restarts": self.z_restarts}
        if self.kernel is not None:
            spec["kernel"] = self.kernel.to_spec()
        return spec


def _raw(kernel: Any) -> np.ndarray:
    return np.concatenate([p.get_raw() for _, p in kernel.named_parameters()] or [np.zeros(0)])


def _set_raw(kernel: Any, raw: np.ndarray) -> None:
    i = 0
    for _, p in kernel.named_parameters():
        p.set_raw(raw[i:i + p.size])
        i += p.size


def _default_groups(X: np.ndarray) -> np.ndarray:
    """Demonstration index per row: a new demonstration starts where input column 0 decreases."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(X[:, 0]) < 0) + 1])
    g = np.zeros(X.shape[0], dtype=np.int64)
    g[starts[1:]] = 1
    return np.cumsum(g)


def _shared_grid(X: np.ndarray, groups: np.ndarray) -> np.ndarray | None:
    """(K, n) row indices when every demonstration (group) has the same inputs in the same order."""
    labels = list(dict.fromkeys(groups.tolist()))
    rows = [np.flatnonzero(groups == g) for g in labels]
    if len(rows) < 2 or len({r.size for r in rows}) != 1:
        return None
    first = X[rows[0]]
    if any(not np.array_equal(X[r], first) for r in rows[1:]):
        return None
    return np.stack(rows)


class _CorrelatedGP:
    """Exact GP of one standardised output with correlated task noise and a white noise.

    Observations ``y_k = f + r_k + e_k`` of ``K`` demonstrations; ``r_k ~ N(0, S)`` (the task
    noise block, correlated within a demonstration), ``e_k ~ N(0, noise I)`` (white observation
    noise, learnt: sensor noise and tremor, which a smooth ``S`` cannot explain), so the noise
    block is ``B = S + noise I``. On a shared grid (``K > 1``, ``Ydev`` the deviations of each
    demonstration from the mean ``y``) the exact log likelihood is
    ``log N(ybar; 0, K_f + B / K) - n/2 log K + sum_k log N(y_k - ybar; 0, B)`` (the second term
    written without its ``K - 1`` degeneracy); with ``K = 1`` it is the plain likelihood with
    the given (full) ``S``.
    """

    def __init__(self, kernel: Any, noise: Parameter):
        self.kernel = kernel
        self.noise = noise
        #: the optimiser's result of the fit that set the hyperparameters (``None``: not optimised)
        self.result: OptimResult | None = None

    def set_data(self, X: np.ndarray, y: np.ndarray, S: np.ndarray, K: int = 1, Ydev: np.ndarray | None = None) -> None:
        """Inputs X (n, d), targets y (n,) (the mean over the K demonstrations on a shared grid),
        task-noise block S (n, n), and the deviations Ydev (K, n) of each demonstration when K > 1."""
        self.X = torch.as_tensor(X, dtype=DTYPE)
        self._y = torch.as_tensor(y, dtype=DTYPE)
        self._S = torch.as_tensor(S, dtype=DTYPE)
        self._K = int(K)
        self._dev = None if Ydev is None or K < 2 else torch.as_tensor(Ydev, dtype=DTYPE)

    def parameters(self) -> list[Parameter]:
        """The free parameters: the kernel's, then the white noise (if free)."""
        return self.kernel.parameters() + ([] if self.noise.fixed else [self.noise])

    def log_marginal_likelihood(self) -> torch.Tensor:
        """The exact log likelihood of the class docstring (differentiable)."""
        n, K, y = self.X.shape[0], self._K, self._y
        B = self._S + self.noise.value * torch.eye(n, dtype=DTYPE)
        L = safe_cholesky(self.kernel.K(self.X) + B / K, what="K + K_r")
        a = cho_solve(L, y)
        out = -0.5 * (y @ a + logdet_from_cholesky(L) + n * LOG_2PI + n * math.log(K))
        if self._dev is not None:
            LB = safe_cholesky(B, what="K_r block")
            V = tri_solve(LB, self._dev.T)
            out = out - 0.5 * ((V * V).sum() + (K - 1) * (logdet_from_cholesky(LB) + n * LOG_2PI))
        return out

    def log_prior(self) -> torch.Tensor:
        out = self.kernel.log_prior()
        if not self.noise.fixed:
            out = out + self.noise.log_prior()
        return out

    def objective(self) -> torch.Tensor:
        """log likelihood + log prior (what the optimiser maximises)."""
        return self.log_marginal_likelihood() + self.log_prior()

    def fit(self, X: np.ndarray, y: np.ndarray, S: np.ndarray, optimize: bool, restarts: int,
            rng: np.random.Generator, maxiter: int, K: int = 1, Ydev: np.ndarray | None = None) -> float:
        """Set the data, optimise the hyperparameters (if ``optimize``; the result in
        :attr:`result`), factorise; returns the objective at the end point."""
        self.set_data(X, y, S, K, Ydev)
        if optimize:
            self.result = maximize(self.objective, self.parameters(), restarts=restarts, seed=rng, maxiter=maxiter)
        with torch.no_grad():
            eye = torch.eye(self.X.shape[0], dtype=DTYPE)
            self.L = safe_cholesky(self.kernel.K(self.X) + (self._S + self.noise.value * eye) / K, what="K + K_r")
            self.alpha = cho_solve(self.L, self._y)
            return float(self.objective())

    def predict(self, Xs: np.ndarray, full_cov: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        with torch.no_grad():
            Xs_t = torch.as_tensor(Xs, dtype=DTYPE)
            Ks = self.kernel.K(self.X, Xs_t)
            mean = (Ks.T @ self.alpha).numpy()
            V = tri_solve(self.L, Ks)
            if full_cov:
                cov = (self.kernel.K(Xs_t) - V.T @ V).numpy()
                return mean, np.clip(np.diagonal(cov), 0.0, None).copy(), cov
            var = (self.kernel.Kdiag(Xs_t) - (V * V).sum(0)).clamp_min(0.0).numpy()
            return mean, var, None


class HeteroscedasticGPPolicy:
    """GP policy whose task uncertainty sigma_r^2(x) is learnt by Algorithm 4.

    Args:
        base: the (unfitted) :class:`GPPolicy` giving the kernel of f and the fit settings
            (``optimize``, ``restarts``, ``normalize_y``, ``replication``, ``seed``, ``maxiter``).
        model: the :class:`MostLikelyHeteroscedastic` configuration.

    ``fit(X, Y, groups=None)``; ``predict(Xs, full_cov=False)`` -> :class:`HeteroscedasticPrediction`;
    ``noise_sd(Xs)`` -> (n*, m) learnt sigma_r; ``policy(Xs)`` -> mean. ``fit_info`` records the
    iterations and the convergence of each.
    """

    type_name = "gp"

    def __init__(self, base: GPPolicy, model: MostLikelyHeteroscedastic):
        self.base = base
        self.model = model
        self.fit_info: dict[str, Any] = {}
        self._fitted = False

    # ------------------------------------------------------------------ helpers
    def _gp_policy(self, noise: float, noise_fixed: bool, kernel: Any = None, restarts: int | None = None) -> GPPolicy:
        b = self.base
        return GPPolicy(kernel=(kernel or b.kernel).copy(), noise=noise, optimize=b.optimize,
                        restarts=b.restarts if restarts is None else restarts,
                        normalize_y=b.normalize_y, replication=b.replication, seed=b.seed,
                        maxiter=b.maxiter, noise_bounds=(min(noise, 1e-9), 1e5) if noise_fixed else b.noise_bounds,
                        noise_fixed=noise_fixed or b.noise_fixed)

    @property
    def is_fitted(self) -> bool:
        return self._fitted

    @property
    def input_dim(self) -> int:
        return int(self._X.shape[1]) if self._fitted else 0

    @property
    def output_dim(self) -> int:
        return int(self._Y.shape[1]) if self._fitted else 0

    # ---------------------------------------------------------------------- fit
    def fit(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray | None = None) -> "HeteroscedasticGPPolicy":
        """Fit on X (N, d), Y (N, m).

        Args:
            groups: (N,) demonstration index of each row (``Dataset.groups()``); the SE-correlated
                task uncertainty only correlates samples of the same demonstration. Default: a new
                demonstration starts wherever input column 0 decreases.
        """
        t0 = time.perf_counter()
        X = np.asarray(X, dtype=np.float64)
        X = X[:, None] if X.ndim == 1 else X
        Y = np.asarray(Y, dtype=np.float64)
        Y = Y[:, None] if Y.ndim == 1 else Y
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        N, m = Y.shape
        self._X, self._Y = X, Y
        self._groups = _default_groups(X) if groups is None else np.asarray(groups).reshape(-1)
        if self._groups.shape[0] != N:
            raise ValueError(f"groups has {self._groups.shape[0]} entries, expected {N}")
        reps = find_replicates(X)
        self._reps = reps
        Xu, inv, counts = reps.unique, reps.inverse, reps.counts
        # scale-aware, as the GP policies (an output whose variances float64 cannot hold: DataError)
        self._y_mean, self._y_std = standardise_outputs(Y, self.base.normalize_y)
        rng = np.random.default_rng(self.base.seed)
        self._zgps, self._white, self._corr_gps, self._corr_gps_prev = [], None, None, None

        # small matrices: threads only cost time (the SE correlation factorises all N samples)
        with small_problem_threads(reps.n if self.model.correlation.is_white else N):
            # step 1: a standard GP
            hom = self._gp_policy(self.base.noise, False).fit(X, Y)
            self._hom = hom  # its fitted kernels start the heteroscedastic fits
            p = hom.predict(Xu)
            mu, var = p.mean, p.var
            nu = np.maximum(counts - 1, 1).astype(np.float64)
            self._nu_u = nu
            self._a_u = counts.astype(np.float64)
            history = []
            converged = False
            for it in range(self.model.max_iter):
                sr2_u = self._fit_log_variance(Xu, inv, counts, nu, mu, var, rng)
                self._fit_mean(X, Y, sr2_u[inv], rng)
                p = self._predict_gauss(Xu)
                mu_new, var_new = p.mean, p.var
                dm = float(np.max(np.sqrt(np.mean((mu_new - mu) ** 2, 0)) / self._y_std))
                ds = float(np.max(np.sqrt(np.mean((np.sqrt(var_new) - np.sqrt(var)) ** 2, 0))
                                  / np.sqrt(np.mean(var, 0))))
                history.append({"iteration": it + 1, "mean_change": dm, "sd_change": ds})
                mu, var = mu_new, var_new
                if dm < self.model.tol_mean and ds < self.model.tol_cov:
                    converged = True
                    break
        self._fitted = True
        outputs = self._output_fit_info(len(history))
        self.fit_info = {"N": N, "n_unique": reps.n, "n_snapped": reps.snapped, "iterations": len(history), "converged": converged,
                         "history": history, "optimized": self.base.optimize,
                         **summed_fit_info([o["mean_gp"] for o in outputs]), "outputs": outputs,
                         "fit_time_s": time.perf_counter() - t0,
                         "correlation": self.model.correlation.to_spec(),
                         **self._predictive_info()}
        self.fit_info["warnings"] = fit_warnings(self.fit_info)  # hyperparameters at a bound
        return self

    def _predictive_info(self) -> dict[str, Any]:
        """fit_info entries: the predictive used (``predictive``), why (``predictive_reason``) and
        the share of the samples at replicated inputs (``replicated_fraction``)."""
        mode, reason = predictive_choice(self._a_u, self.model.predictive, self.model.dof)
        a = self._a_u
        return {"predictive": mode, "predictive_reason": reason,
                "replicated_fraction": float(a[a >= 2].sum() / a.sum())}

    def _output_fit_info(self, iterations: int) -> list[dict[str, Any]]:
        """Per output, the fit info of :func:`lfdkit.policies.gp.output_fit_info` (optimiser
        convergence, log marginal likelihood, learnt kernel and noise) of the final GP of f
        (``mean_gp``, standardised units; with the SE correlation the white noise is the learnt
        ``noise``) and of the log-variance GP on z (``noise_gp``, its prior mean ``prior_mean``;
        its noise is the known ``Var(log v_i)``, ``None`` here, or learnt with
        ``bias_correction=False``). ``optimized_in_iteration``: the iteration whose optimisation
        the convergence fields describe (the mean GP's hyperparameters are refitted in every
        iteration with the white correlation, in the first only with the SE one)."""
        outputs = []
        for j, zinfo in enumerate(self._zinfo):
            if self._white is not None:
                mean = dict(self._white.fit_info["outputs"][j])
                mean["optimized_in_iteration"] = iterations if self.base.optimize else None
            else:
                gp = self._corr_gps[j]
                mean = output_fit_info(gp, gp.result)
                mean["optimized_in_iteration"] = 1 if gp.result is not None else None
            noise = dict(zinfo, optimized_in_iteration=iterations)
            outputs.append({"mean_gp": mean, "noise_gp": noise})
        return outputs

    def _fit_log_variance(self, Xu, inv, counts, nu, mu, var, rng) -> np.ndarray:
        """Steps 2-3: z = log v (6.54), a GP on z, sigma_r^2 = exp(mu_z + var_z / 2) (6.56)."""
        Y = self._Y
        n, m = mu.shape
        sr2 = np.empty((n, m))
        prev = getattr(self, "_zgps", None)
        self._zgps, self._zbar, self._zinfo = [], [], []
        for j in range(m):
            # warm start: after the first iteration, from the previous log-variance kernel
            kz = prev[j].kernel.copy() if prev else self.model.z_kernel()
            restarts = 0 if prev else self.model.z_restarts
            r2 = np.bincount(inv, (Y[:, j] - mu[inv, j]) ** 2, minlength=n) / counts
            if self.model.bias_correction and self.model.correlation.is_white:
                # (6.54) with the squared residuals averaged over the replicates of each input
                v = 0.5 * (r2 + var[:, j])
                moments = np.array([log_variance_moments(float(a)) for a in nu])
            elif self.model.bias_correction:
                # SE path: (6.54) where an input has one sample; with a >= 2 replicates the
                # unbiased replicate variance around the replicate mean (the fixed point of 6.54
                # when mu = ybar, without feeding the smoothed mean back into the variance, which
                # makes the iteration oscillate with correlated noise); the learnt white noise is
                # modelled apart and removed
                ybar = np.bincount(inv, Y[:, j], minlength=n) / counts
                s2 = np.bincount(inv, (Y[:, j] - ybar[inv]) ** 2, minlength=n) / np.maximum(counts - 1, 1)
                rep = counts >= 2
                v = np.where(rep, s2, 0.5 * (r2 + var[:, j]))
                if getattr(self, "_corr_gps", None):
                    white = float(self._corr_gps[j].noise.numpy()) * self._y_std[j] ** 2
                    v = np.maximum(v - white, 0.05 * v)
                moments = np.array([_sample_log_variance_moments(float(a)) if r else log_variance_moments(1.0)
                                    for a, r in zip(nu, rep)])
            if self.model.bias_correction:
                v = np.maximum(v, 1e-10 * self._y_std[j] ** 2)  # a phase where all replicates coincide
                z = np.log(np.maximum(v, 1e-300)) - moments[:, 0]
                gp = ExactGP(kz, noise=None, replication="off")
                zbar = float(np.mean(z))
                gp.set_data(Xu, z - zbar, noise_var=moments[:, 1])
            else:  # textbook: one z per sample, homoscedastic noise on z learnt
                r2 = (Y[:, j] - mu[inv, j]) ** 2
                z = np.log(np.maximum(0.5 * (r2 + var[inv, j]), 1e-300))
                gp = ExactGP(kz, noise=Parameter(0.5), replication="auto")
                zbar = float(np.mean(z))
                gp.set_data(self._X, z - zbar)
            res = maximize(gp.objective, gp.parameters(), restarts=restarts, seed=rng)
            gp.fit_posterior()
            lp = gp.predict(Xu)
            sr2[:, j] = np.exp(lp.mean + zbar + 0.5 * lp.var)
            self._zgps.append(gp)
            self._zbar.append(zbar)
            self._zinfo.append({**output_fit_info(gp, res), "prior_mean": zbar})
        return sr2

    def _fit_mean(self, X, Y, sr2, rng, kernels: list | None = None) -> None:
        """Step 4: the heteroscedastic GP with K_r = sigma_r sigma_r^T c.

        ``kernels``: restore these fitted kernels of f (one per output) without optimising.
        """
        corr = self.model.correlation
        self._sr2_train = sr2
        if kernels is not None:
            self._restore_mean(X, Y, sr2, kernels)
            return
        if corr.is_white:
            # warm start after the first iteration: previous kernel of output 0, no restarts
            prev = getattr(self, "_white", None)
            kernel = (prev if prev is not None else self._hom).gps[0].kernel
            self._white = self._gp_policy(self.model.nugget, True, kernel=kernel,
                                          restarts=0 if prev is not None else None).fit(X, Y, noise_var=sr2)
            self._corr_gps = None
            return
        self._white = None
        prev = getattr(self, "_corr_gps_prev", None)
        self._corr_gps = []
        for j in range(Y.shape[1]):
            Xf, ys, S, K, Ydev = self._correlated_problem(X, Y, sr2, j)
            if prev:
                # the O(N^3) path: hyperparameters of f (and the white noise) are fitted in the
                # first iteration only
                gp = _CorrelatedGP(prev[j].kernel, prev[j].noise)
                gp.fit(Xf, ys, S, False, 0, rng, self.base.maxiter, K, Ydev)
                gp.result = prev[j].result  # how its hyperparameters were found (first iteration)
            else:
                # first iteration: start from the homoscedastic fit and from the given kernel
                # (the likelihood is multimodal: a vanishing lengthscale can be a local optimum)
                cands, values = [], []
                for start in (self._hom.gps[j].kernel, self.base.kernel):
                    cand = _CorrelatedGP(start.copy(), self._white_noise_parameter())
                    values.append(cand.fit(Xf, ys, S, self.base.optimize, self.base.restarts, rng,
                                           self.base.maxiter, K, Ydev))
                    cands.append(cand)
                    if not self.base.optimize:
                        break
                best = int(np.argmax(values))
                gp = cands[best]
                if self.base.optimize:  # the convergence of the kept fit, the starts of both
                    gp.result = combine_results([c.result for c in cands], best)
            self._corr_gps.append(gp)
        self._corr_gps_prev = self._corr_gps

    def _white_noise_parameter(self) -> Parameter:
        b = self.base
        return Parameter(b.noise, bounds=b.noise_bounds, fixed=b.noise_fixed)

    def _restore_mean(self, X, Y, sr2, kernels: list, noises: list | None = None) -> None:
        if self.model.correlation.is_white:
            b = self.base
            pol = GPPolicy(kernel=kernels[0].copy(), noise=self.model.nugget, optimize=False,
                           normalize_y=b.normalize_y, replication=b.replication,
                           noise_bounds=(min(self.model.nugget, 1e-9), 1e5), noise_fixed=True)
            pol.fit(X, Y, noise_var=sr2)
            for j, k in enumerate(kernels):  # per-output kernels, refactorised
                pol.gps[j].kernel = k
                pol.gps[j].fit_posterior()
            self._white = pol
            return
        self._corr_gps = []
        for j, k in enumerate(kernels):
            Xf, ys, S, K, Ydev = self._correlated_problem(X, Y, sr2, j)
            gp = _CorrelatedGP(k, noises[j])
            gp.fit(Xf, ys, S, False, 0, np.random.default_rng(0), 1, K, Ydev)
            self._corr_gps.append(gp)

    def _correlated_problem(self, X, Y, sr2, j):
        """(inputs, targets, task-noise block S, K, deviations) of the SE-correlated GP of output j.

        When every demonstration has the same input grid (e.g. after alignment), the noise of each
        of the K demonstrations is the same block ``S = K_r,grid`` (+ white noise), and the GP on
        all N samples is computed exactly on the grid (``O(n^3)`` instead of ``O(N^3)``): target
        the mean over demonstrations, plus the within-demonstration scatter in the likelihood.
        Otherwise the full N x N matrix, correlated within each demonstration.
        """
        corr = self.model.correlation
        ys = (Y[:, j] - self._y_mean[j]) / self._y_std[j]
        s = np.sqrt(sr2[:, j]) / self._y_std[j]
        grid = _shared_grid(X, self._groups)
        if grid is not None:
            Xg = X[grid[0]]
            sg = s[grid[0]]
            Yk = ys[grid]
            ybar = Yk.mean(axis=0)
            return Xg, ybar, sg[:, None] * sg[None, :] * corr(Xg), grid.shape[0], Yk - ybar
        same = self._groups[:, None] == self._groups[None, :]
        return X, ys, s[:, None] * s[None, :] * corr(X) * same, 1, None

    # ------------------------------------------------------------------ predict
    def log_task_variance(self, Xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n*, m) mean and variance of the z-GP posterior of log sigma_r^2 at Xs."""
        Xs = np.asarray(Xs, dtype=np.float64)
        Xs = Xs[:, None] if Xs.ndim == 1 else Xs
        mz = np.empty((Xs.shape[0], len(self._zgps)))
        vz = np.empty_like(mz)
        for j, gp in enumerate(self._zgps):
            lp = gp.predict(Xs)
            mz[:, j] = lp.mean + self._zbar[j]
            vz[:, j] = lp.var
        return mz, vz

    def noise_sd(self, Xs: np.ndarray) -> np.ndarray:
        """(n*, m) learnt task-uncertainty standard deviation sigma_r(x*) (log-normal mean, 6.56)."""
        mz, vz = self.log_task_variance(Xs)
        return np.sqrt(np.exp(mz + 0.5 * vz))

    def _predict_gauss(self, Xs: np.ndarray, full_cov: bool = False) -> Prediction:
        Xs = np.asarray(Xs, dtype=np.float64)
        Xs = Xs[:, None] if Xs.ndim == 1 else Xs
        mz, vz = self.log_task_variance(Xs)
        sr2 = np.exp(mz + 0.5 * vz)
        if self._white is not None:
            return self._white.predict(Xs, full_cov=full_cov, noise_var=sr2)
        ns, m = Xs.shape[0], len(self._corr_gps)
        mean = np.empty((ns, m))
        lvar = np.empty((ns, m))
        nvar = np.empty((ns, m))
        wvar = np.empty((ns, m))
        lcov = np.empty((m, ns, ns)) if full_cov else None
        cov = np.empty((m, ns, ns)) if full_cov else None
        C = self.model.correlation(Xs) if full_cov else None
        for j, gp in enumerate(self._corr_gps):
            s2 = self._y_std[j] ** 2
            mu, v, c = gp.predict(Xs, full_cov)
            mean[:, j] = mu * self._y_std[j] + self._y_mean[j]
            lvar[:, j] = v * s2
            white = float(gp.noise.numpy()) * s2
            nvar[:, j] = sr2[:, j] + white
            if full_cov:
                sd = np.sqrt(sr2[:, j])
                lcov[j] = c * s2
                cov[j] = lcov[j] + sd[:, None] * sd[None, :] * C + white * np.eye(ns)
            wvar[:, j] = white  # the correlated task noise sigma_r^2 is not white (via-points condition it)
        return Prediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, cov=cov, latent_cov=lcov,
                          white_var=wvar)

    def predict(self, Xs: np.ndarray, full_cov: bool = False) -> HeteroscedasticPrediction:
        """Predictive distribution of the policy (6.41)-(6.42) at Xs (n*, d).

        ``var``/``cov`` include the task uncertainty; ``latent_var``/``latent_cov`` are the
        uncertainty of the mean alone (Sigma* of 6.39); ``task_var`` is sigma_r^2(x*).
        With ``predictive="student_t"``, ``dof`` and ``scale`` describe the per-point Student-t.
        """
        if not self._fitted:
            raise RuntimeError("HeteroscedasticGPPolicy.predict before fit")
        if isinstance(Xs, Mapping):  # name -> values, encoded with the pipeline's input schema
            from lfdkit.inputs import as_design

            Xs = as_design(self, Xs)
        Xs = np.asarray(Xs, dtype=np.float64)
        Xs = Xs[:, None] if Xs.ndim == 1 else Xs
        g = self._predict_gauss(Xs, full_cov)
        mz, vz = self.log_task_variance(Xs)
        task_var = np.exp(mz + 0.5 * vz)
        dof = scale = None
        s2z = vz
        mode, _ = predictive_choice(self._a_u, self.model.predictive, self.model.dof)
        if mode == "student_t":
            Xu = self._reps.unique
            near = np.argmin(np.sum((Xs[:, None, :] - Xu[None, :, :]) ** 2, 2), 1)
            a = np.broadcast_to(self._a_u[near][:, None], mz.shape)
            if self.model.dof is not None:
                alpha = np.full_like(mz, self.model.dof / 2)
            else:
                # sampling variance of the log-variance estimate at the nearest unique input; only
                # where that input is replicated (a >= 2): at a single sample (nu = 1) it would
                # be psi'(1/2) = pi^2/2 and give dof = 1, a Cauchy (issue 9) - Gaussian there
                rep = a >= 2
                s2z = np.where(rep, vz + sp.polygamma(1, np.maximum(a - 1, 1) / 2), vz)
                alpha = np.where(rep, inverse_trigamma(np.where(rep, s2z, 1.0)), np.inf)
            fin = np.isfinite(alpha)
            af = np.where(fin, alpha, 1.0)
            task_scale2 = np.exp(mz + sp.digamma(af)) / af  # beta / alpha
            dof = 2 * alpha  # inf: Gaussian (6.41) at that point
            # uncertainty of the mean: at least the sampling variance of a mean of a replicates
            # (the deviations of one demonstration are correlated along the phase, which the
            # white model's latent variance ignores): the t prediction interval s^2 (1 + 1/a)
            mean_var = np.where(a >= 2, np.maximum(g.latent_var, task_scale2 / a), g.latent_var)
            scale = np.where(fin, np.sqrt(task_scale2 + mean_var + (g.noise_var - task_var)), np.sqrt(g.var))
        return HeteroscedasticPrediction(
            mean=g.mean, var=g.var, latent_var=g.latent_var, noise_var=g.noise_var, cov=g.cov,
            latent_cov=g.latent_cov, white_var=g.white_var, task_var=task_var, log_task_var=mz, log_task_var_var=s2z,
            dof=dof, scale=scale if scale is not None else np.sqrt(g.var))

    def __call__(self, Xs: np.ndarray) -> np.ndarray:
        """The predictive mean (n*, m)."""
        return self.predict(Xs).mean

    def to_spec(self) -> dict:
        spec = self.base.to_spec()
        spec["uncertainty"] = self.model.to_spec()
        return spec

    def copy(self) -> "HeteroscedasticGPPolicy":
        return copy.deepcopy(self)

    # ----------------------------------------------------------- save/load
    @saves_input_schema
    def save(self, directory: Any) -> Any:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle); :func:`lfdkit.load_policy` reads them.

        Saved: the training data, the log-variance data and the fitted hyperparameters (exact raw
        values), so that the reloaded policy predicts the same without re-running Algorithm 4.
        """
        import json

        from lfdkit.persist import write_policy

        if not self._fitted:
            raise RuntimeError("HeteroscedasticGPPolicy.save before fit")
        m = self._Y.shape[1]
        arrays: dict[str, np.ndarray] = {"X": self._X, "Y": self._Y, "groups": self._groups,
                                         "y_mean": self._y_mean, "y_std": self._y_std, "nu_u": self._nu_u,
                                         "a_u": self._a_u,
                                         "sr2_train": self._sr2_train}
        outputs = []
        for j in range(m):
            zgp = self._zgps[j]
            arrays[f"z_X_{j}"] = zgp.X.numpy()
            arrays[f"z_y_{j}"] = zgp.y.numpy()
            arrays[f"z_raw_kernel_{j}"] = _raw(zgp.kernel)
            if zgp.noise_var is not None:
                arrays[f"z_noise_var_{j}"] = zgp.noise_var.numpy()
            if zgp.noise is not None:
                arrays[f"z_raw_noise_{j}"] = zgp.noise.get_raw()
            fk = self._white.gps[j].kernel if self._white is not None else self._corr_gps[j].kernel
            arrays[f"f_raw_kernel_{j}"] = _raw(fk)
            if self._corr_gps is not None:
                arrays[f"f_raw_noise_{j}"] = self._corr_gps[j].noise.get_raw()
            outputs.append({"kernel": fk.to_spec(), "z_kernel": zgp.kernel.to_spec(), "z_mean": self._zbar[j]})
        meta = {"policy": self.to_spec(), "outputs": outputs,
                "shapes": {"N": int(self._X.shape[0]), "input_dim": self.input_dim, "output_dim": m},
                "fit_info": json.loads(json.dumps(self.fit_info, default=float))}
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict, arrays: dict, build_kernel: Any) -> None:
        """Restore a fitted state written by :meth:`save` (called by ``lfdkit.load_policy``, which
        has checked X, Y, the standardisation and ``outputs`` against each other; a missing entry
        or a raw vector of the wrong length is a :class:`DataError` naming the file)."""
        from lfdkit.errors import DataError
        from lfdkit.persist import saved_raw

        def params(kernel: Any) -> list:
            return [p for _, p in kernel.named_parameters()]

        X = np.asarray(arrays["X"], dtype=np.float64)
        Y = np.asarray(arrays["Y"], dtype=np.float64)
        if Y.ndim != 2 or len(meta["outputs"]) != Y.shape[1]:
            raise DataError(f"'outputs' describes {len(meta['outputs'])} outputs, Y has shape {Y.shape}")
        if np.shape(arrays["groups"]) != (X.shape[0],) or np.shape(arrays["sr2_train"]) != (X.shape[0], Y.shape[1]):
            raise DataError(f"the arrays 'groups' {np.shape(arrays['groups'])} / 'sr2_train' "
                            f"{np.shape(arrays['sr2_train'])} must have shape ({X.shape[0]},) / {Y.shape}")
        self._X, self._Y = X, Y
        self._groups = np.asarray(arrays["groups"])
        self._y_mean = np.asarray(arrays["y_mean"], dtype=np.float64)
        self._y_std = np.asarray(arrays["y_std"], dtype=np.float64)
        self._nu_u = np.asarray(arrays["nu_u"], dtype=np.float64)
        self._a_u = np.asarray(arrays["a_u"], dtype=np.float64)
        self._reps = find_replicates(X)
        for key, a in (("nu_u", self._nu_u), ("a_u", self._a_u)):  # per unique input: counts >= 1
            if a.shape != (self._reps.n,) or not (np.isfinite(a).all() and (a >= 1).all()):
                raise DataError(f"{getattr(arrays, 'source', 'arrays.npz')}: array {key!r} must hold {self._reps.n} counts >= 1 "
                                f"(one per unique input of 'X'), got shape {a.shape}")
        self._zgps, self._zbar = [], []
        for j, out in enumerate(meta["outputs"]):
            kz = build_kernel(out["z_kernel"])
            _set_raw(kz, saved_raw(arrays, f"z_raw_kernel_{j}", params(kz)))
            noise = None
            if f"z_raw_noise_{j}" in arrays:
                noise = Parameter(0.5)
                noise.set_raw(saved_raw(arrays, f"z_raw_noise_{j}", [noise]))
            gp = ExactGP(kz, noise=noise, replication="off" if noise is None else "auto")
            gp.set_data(arrays[f"z_X_{j}"], arrays[f"z_y_{j}"], noise_var=arrays.get(f"z_noise_var_{j}"))
            gp.fit_posterior()
            self._zgps.append(gp)
            self._zbar.append(float(out["z_mean"]))
        kernels = []
        for j, out in enumerate(meta["outputs"]):
            k = build_kernel(out["kernel"])
            _set_raw(k, saved_raw(arrays, f"f_raw_kernel_{j}", params(k)))
            kernels.append(k)
        sr2 = np.asarray(arrays["sr2_train"], dtype=np.float64)
        self._white, self._corr_gps = None, None
        noises = None
        if not self.model.correlation.is_white:
            noises = []
            for j in range(len(kernels)):
                p = self._white_noise_parameter()
                p.set_raw(saved_raw(arrays, f"f_raw_noise_{j}", [p]))
                noises.append(p)
        self._sr2_train = sr2
        self._restore_mean(X, Y, sr2, kernels, noises)
        self.fit_info = dict(meta.get("fit_info", {}))
        self.fit_info.update(self._predictive_info())  # what predict() uses (also for older saves)
        self._fitted = True
