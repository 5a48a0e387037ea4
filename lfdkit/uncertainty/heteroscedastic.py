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
4. the heteroscedastic GP on the data with ``K_r = sigma_r sigma_r^T * c``. White ``c``: the
   shared :class:`~lfdkit.gp.exact.ExactGP` on the n unique inputs with the replicate
   statistics, as hetGP (Binois, Gramacy & Ludkovski 2018): targets ``ybar_i``, noise variances
   ``lam_i / a_i`` with ``lam_i = sigma_r^2(x_i) + nugget``, plus the kernel-free
   :func:`~lfdkit.gp.replication.replicated_lml_offset` of the within-replicate sums of squares
   (thesis 6.110-6.112), so ``lml`` is that of all N samples; its kernel hyperparameters are
   re-fitted in every iteration, warm-started from the previous iteration of the same output
   (the first from step 1's fit, which made the restarts). ``replication: off`` (or a kernel with
   index-dependent terms) fits the same model on all N samples. SE ``c``:
   :class:`CorrelatedNoiseGP`, the shared ``ExactGP`` with the dense noise block, correlated
   within each demonstration; its kernel hyperparameters are fitted in the first iteration only;
5. repeat from 2 until the RMS change of the predictive mean at the training inputs is below
   ``tol_mean`` (relative to each output's std) and the RMS relative change of the predictive
   standard deviation below ``tol_cov``, or ``max_iter`` iterations. The log-variance GPs are
   warm-started too (``z_restarts`` in the first iteration only).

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
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.special as sp
import scipy.stats as st
import torch

from lfdkit.gp.exact import ExactGP, log_marginal_likelihood, posterior
from lfdkit.gp.linalg import logdet_from_cholesky, safe_cholesky, tri_solve
from lfdkit.gp.optimize import OptimResult, combine_results, maximize
from lfdkit.gp.params import DTYPE, Parameter
from lfdkit.gp.replication import find_replicates, replicate_statistics, replicated_lml_offset
from lfdkit.gp.threads import small_problem_threads
from lfdkit.policies.base import GPPolicyBase, add_noise_diag, as_2d, pack_raw, unpack_raw
from lfdkit.policies.gp import (
    GPPolicy,
    Prediction,
    fit_warnings,
    output_fit_info,
    summed_fit_info,
    white_kernel_var,
)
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


class CorrelatedNoiseGP(ExactGP):
    """The shared :class:`~lfdkit.gp.exact.ExactGP` of f for one standardised output under an
    SE-correlated task noise (step 4 of Algorithm 4): a dense task-noise block ``S``
    (``noise_cov``, thesis 6.43) plus the learnt white noise ``noise``. On a grid shared by ``K``
    demonstrations it is the GP of the mean over demonstrations, ``Ky = K_f + (S + noise I) / K``,
    plus the likelihood of each demonstration's deviations from that mean,
    ``sum_k log N(y_k - ybar; 0, S + noise I) - n/2 log K`` (``offset``; the ``K - 1``
    degeneracy of the deviations written out); otherwise (``K = 1``) the GP on all N samples
    with the full block. ``log_marginal_likelihood`` is the exact log likelihood of all N samples
    (differentiable in the kernel and the white noise); the posterior is the shared one.

    (The white correlation needs no subclass: its GP of f is a plain ``ExactGP`` on the unique
    inputs with the replicate statistics, :meth:`HeteroscedasticGPPolicy._white_problem`.)

    Attributes:
        scale: ``K``: the white noise enters the averaged observations as ``noise / K``.
        noise_cov: (n, n) tensor or ``None``.
        offset: ``offset(noise) -> tensor`` or ``None``: the likelihood terms outside the GP.
        result: the optimiser's result of the fit that set the hyperparameters (``None``: none).
    """

    def __init__(self, kernel: Any, noise: Parameter | None):
        super().__init__(kernel, noise=noise, replication="off")
        self.scale = 1
        self.noise_cov: torch.Tensor | None = None
        self.offset: Any = None
        self.result: OptimResult | None = None

    def set_problem(self, X: np.ndarray, y: np.ndarray, noise_var: np.ndarray | None = None,
                    noise_cov: np.ndarray | None = None, scale: int = 1, offset: Any = None) -> None:
        """Inputs X (n, d), targets y (n,), fixed noise variances (n,), noise block (n, n)."""
        self.set_data(X, y, noise_var=noise_var)
        self.scale = int(scale)
        self.noise_cov = None if noise_cov is None else torch.as_tensor(noise_cov, dtype=DTYPE)
        self.offset = offset

    def noise_vector(self) -> torch.Tensor:
        """(n,) ``noise / scale + noise_var``, differentiable in the white noise."""
        assert self.X is not None
        r = torch.zeros(self.X.shape[0], dtype=DTYPE)
        if self.noise is not None:
            r = r + self.noise.value / self.scale
        if self.noise_var is not None:
            r = r + self.noise_var
        return r

    def log_marginal_likelihood(self) -> torch.Tensor:
        """The exact log likelihood of all N samples (see the class docstring)."""
        out = log_marginal_likelihood(self.kernel, self.X, self.y, self.noise_vector(), None, what="K + K_r",
                                      noise_cov=self.noise_cov)
        return out if self.offset is None else out + self.offset(self.noise)

    def fit_posterior(self) -> Any:
        self._post = posterior(self.kernel, self.X, self.y, self.noise_vector(), None, what="K + K_r",
                               noise_cov=self.noise_cov)
        return self._post


def _deviation_term(S: np.ndarray, dev: np.ndarray) -> Any:
    """``offset(noise)`` of the shared-grid SE problem: the log likelihood of the deviations
    ``dev`` (K, n) of each demonstration from the mean under ``B = S + noise I``, without the
    ``K - 1`` degeneracy, and ``-n/2 log K`` (:class:`CorrelatedNoiseGP`)."""
    St = torch.as_tensor(S, dtype=DTYPE)
    D = torch.as_tensor(dev, dtype=DTYPE).T
    K, n = dev.shape
    eye = torch.eye(n, dtype=DTYPE)

    def offset(noise: Parameter) -> torch.Tensor:
        LB = safe_cholesky(St + noise.value * eye, what="K_r block")
        V = tri_solve(LB, D)
        return -0.5 * ((V * V).sum() + (K - 1) * (logdet_from_cholesky(LB) + n * LOG_2PI) + n * math.log(K))

    return offset


class HeteroscedasticGPPolicy(GPPolicyBase):
    """GP policy whose task uncertainty sigma_r^2(x) is learnt by Algorithm 4.

    Built on the shared GP stack: :class:`~lfdkit.policies.base.GPPolicyBase` (settings, data,
    scaling, queries, save/load), :class:`~lfdkit.policies.gp.GPPolicy` for step 1,
    :class:`~lfdkit.gp.exact.ExactGP` for the log-variance GPs and (as :class:`CorrelatedNoiseGP`) the
    GPs of f, :func:`~lfdkit.gp.optimize.maximize` for every hyperparameter fit.

    Args:
        base: the (unfitted) :class:`GPPolicy` giving the kernel of f and the fit settings
            (``optimize``, ``restarts``, ``normalize_y``, ``replication``, ``seed``, ``maxiter``,
            ``noise`` and its bounds).
        model: the :class:`MostLikelyHeteroscedastic` configuration.

    ``fit(X, Y, groups=None)``; ``predict(Xs, full_cov=False)`` -> :class:`HeteroscedasticPrediction`;
    ``noise_sd(Xs)`` -> (n*, m) learnt sigma_r; ``policy(Xs)`` -> mean. ``fit_info`` records the
    iterations and the convergence of each. ``gps``: the GP of f of each output (an ``ExactGP``
    on the unique inputs with the white correlation, a :class:`CorrelatedNoiseGP` with the SE one).
    """

    type_name = "gp"
    _label = "HeteroscedasticGPPolicy"
    #: ``fit(X, Y, groups=)``: the demonstration of each row (lfdkit.contracts.Policy)
    takes_groups = True

    def __init__(self, base: GPPolicy, model: MostLikelyHeteroscedastic):
        super().__init__(base.optimize, base.restarts, base.normalize_y, base.replication, base.seed,
                         base.maxiter, base.noise_bounds, base.noise_fixed)
        self.base = base
        self.model = model
        self.gps: list[ExactGP] = []
        #: per output: the optimiser's result of the last fit of f (``None``: not optimised) and the
        #: kernel-free part of its log likelihood (:func:`replicated_lml_offset`; 0 on all samples)
        self._mean_results: list[OptimResult | None] = []
        self._lml_offset: list[float] = []
        self._zgps: list[ExactGP] = []
        self._zbar: list[float] = []
        self._z_results: list[OptimResult | None] = []

    # ------------------------------------------------------------------ helpers
    def _homoscedastic(self) -> GPPolicy:
        """Step 1's standard GP: the base policy's settings, on a copy of its kernel."""
        b = self.base
        return GPPolicy(kernel=b.kernel.copy(), noise=b.noise, optimize=b.optimize, restarts=b.restarts,
                        normalize_y=b.normalize_y, replication=b.replication, seed=b.seed, maxiter=b.maxiter,
                        noise_bounds=b.noise_bounds, noise_fixed=b.noise_fixed)

    @property
    def _unique_path(self) -> bool:
        """Whether the white-correlation GPs of f work on the unique inputs (replicate statistics)."""
        return self.replication == "auto" and not self.base.kernel.depends_on_index

    @property
    def _a_u(self) -> np.ndarray:
        """(n,) replicate counts a_i of the unique training inputs (float64)."""
        return self._reps.counts.astype(np.float64)

    # ---------------------------------------------------------------------- fit
    def fit(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray | None = None) -> "HeteroscedasticGPPolicy":
        """Fit on X (N, d), Y (N, m) by Algorithm 4 (module docstring).

        Args:
            groups: (N,) demonstration index of each row (``Dataset.groups()``); the SE-correlated
                task uncertainty only correlates samples of the same demonstration. Default: a new
                demonstration starts wherever input column 0 decreases.
        """
        t0 = time.perf_counter()
        X, Y = as_2d(X, "X"), as_2d(Y, "Y")
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        N, m = Y.shape
        self._X, self._Y, self._noise_var = X, Y, None
        self._groups = _default_groups(X) if groups is None else np.asarray(groups).reshape(-1)
        if self._groups.shape[0] != N:
            raise ValueError(f"groups has {self._groups.shape[0]} entries, expected {N}")
        self._reps = reps = find_replicates(X)
        self._set_scaling(Y)  # scale-aware (an output whose variances float64 cannot hold: DataError)
        rng = np.random.default_rng(self.seed)
        self.gps, self._zgps, self._z_results, self._mean_results = [], [], [], []
        white = self.model.correlation.is_white
        # small matrices: threads only cost time (the SE correlation factorises all N samples)
        with small_problem_threads(reps.n if white else N):
            hom = self._homoscedastic().fit(X, Y)  # step 1: a standard GP
            p = hom.predict(reps.unique)
            mu, var = p.mean, p.var
            history = []
            converged = False
            for it in range(self.model.max_iter):
                sr2_u = self._fit_log_variance(mu, var, rng)  # steps 2-3
                self._sr2_train = sr2_u[reps.inverse]
                if white:  # step 4
                    self._fit_mean_white(sr2_u, hom, rng)
                else:
                    self._fit_mean_correlated(self._sr2_train, hom, rng)
                p = self._predict_gauss(reps.unique)
                dm, ds = self._change(p, mu, var)
                history.append({"iteration": it + 1, "mean_change": dm, "sd_change": ds})
                mu, var = p.mean, p.var
                if dm < self.model.tol_mean and ds < self.model.tol_cov:  # step 5
                    converged = True
                    break
        outputs = self._output_fit_info(len(history))
        self.fit_info = {"N": N, "n_unique": reps.n, "n_snapped": reps.snapped, "replication_tol": reps.tol,
                         "iterations": len(history), "converged": converged, "history": history,
                         "optimized": self.optimize, **summed_fit_info([o["mean_gp"] for o in outputs]),
                         "outputs": outputs, "fit_time_s": time.perf_counter() - t0,
                         "correlation": self.model.correlation.to_spec(), **self._predictive_info()}
        self.fit_info["warnings"] = fit_warnings(self.fit_info)  # hyperparameters at a bound
        return self

    def _change(self, p: Prediction, mu: np.ndarray, var: np.ndarray) -> tuple[float, float]:
        """Step 5's measures between the predictive ``p`` and ``mu``, ``var`` (n, m) at the unique
        inputs: the largest over outputs of the RMS change of the mean relative to the output's
        std, and of the RMS change of the predictive sd relative to the RMS sd."""
        dm = float(np.max(np.sqrt(np.mean((p.mean - mu) ** 2, 0)) / self._y_std))
        ds = float(np.max(np.sqrt(np.mean((np.sqrt(p.var) - np.sqrt(var)) ** 2, 0)) / np.sqrt(np.mean(var, 0))))
        return dm, ds

    def _predictive_info(self) -> dict[str, Any]:
        """fit_info entries: the predictive used (``predictive``), why (``predictive_reason``) and
        the share of the samples at replicated inputs (``replicated_fraction``)."""
        a = self._a_u
        mode, reason = predictive_choice(a, self.model.predictive, self.model.dof)
        return {"predictive": mode, "predictive_reason": reason,
                "replicated_fraction": float(a[a >= 2].sum() / a.sum())}

    def _output_fit_info(self, iterations: int) -> list[dict[str, Any]]:
        """Per output, the fit info of :func:`lfdkit.policies.gp.output_fit_info` (optimiser
        convergence, log marginal likelihood of all N samples, learnt kernel and noise) of the
        final GP of f (``mean_gp``, standardised units; with the white correlation ``noise`` is the
        fixed ``nugget``, with the SE correlation the learnt white noise) and of the log-variance
        GP on z (``noise_gp``, its prior mean ``prior_mean``; its noise is the known
        ``Var(log v_i)``, ``None`` here, or learnt with ``bias_correction=False``).
        ``optimized_in_iteration``: the iteration whose optimisation the convergence fields
        describe (the GP of f is refitted, warm-started, in every iteration with the white
        correlation, in the first only with the SE one)."""
        outputs = []
        white = self.model.correlation.is_white
        for j, gp in enumerate(self.gps):
            zinfo = {**output_fit_info(self._zgps[j], self._z_results[j]), "prior_mean": self._zbar[j]}
            if white:
                mean = output_fit_info(gp, self._mean_results[j])
                for key in ("lml", "log_posterior"):  # of all N samples (the replicate statistics' part)
                    if key in mean:
                        mean[key] += self._lml_offset[j]
                mean["noise"] = self.model.nugget
                mean["optimized_in_iteration"] = iterations if self.optimize else None
            else:
                mean = output_fit_info(gp, gp.result)
                mean["optimized_in_iteration"] = 1 if gp.result is not None else None
            outputs.append({"mean_gp": mean, "noise_gp": dict(zinfo, optimized_in_iteration=iterations)})
        return outputs

    def _fit_log_variance(self, mu: np.ndarray, var: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Steps 2-3 on the n unique inputs: z = log v (6.54) from the replicate statistics, a GP
        on z, sigma_r^2 = exp(mu_z + var_z / 2) (6.56); ``mu``, ``var`` (n, m) the current
        predictive at the unique inputs. Returns sigma_r^2 (n, m), data units. Each log-variance
        GP starts from the previous iteration's kernel (no restarts after the first)."""
        Y, reps = self._Y, self._reps
        Xu, inv, counts = reps.unique, reps.inverse, reps.counts
        n, m = mu.shape
        nu = np.maximum(counts - 1, 1).astype(np.float64)
        sr2 = np.empty((n, m))
        prev = self._zgps
        self._zgps, self._zbar, self._z_results = [], [], []
        for j in range(m):
            kz = prev[j].kernel.copy() if prev else self.model.z_kernel()
            restarts = 0 if prev else self.model.z_restarts
            ybar, ss = replicate_statistics(Y[:, j], reps)
            r2 = (ss + counts * (ybar - mu[:, j]) ** 2) / counts  # mean_j (y_ij - mu_i)^2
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
                rep = counts >= 2
                v = np.where(rep, ss / np.maximum(counts - 1, 1), 0.5 * (r2 + var[:, j]))
                if self.gps:
                    v = np.maximum(v - float(self.gps[j].noise.numpy()) * self._y_std[j] ** 2, 0.05 * v)
                moments = np.array([_sample_log_variance_moments(float(a)) if r else log_variance_moments(1.0)
                                    for a, r in zip(nu, rep)])
            if self.model.bias_correction:
                v = np.maximum(v, 1e-10 * self._y_std[j] ** 2)  # a phase where all replicates coincide
                z = np.log(np.maximum(v, 1e-300)) - moments[:, 0]
                gp = ExactGP(kz, noise=None, replication="off")
                zbar = float(np.mean(z))
                gp.set_data(Xu, z - zbar, noise_var=moments[:, 1])
            else:  # textbook: one z per sample, homoscedastic noise on z learnt
                z = np.log(np.maximum(0.5 * ((Y[:, j] - mu[inv, j]) ** 2 + var[inv, j]), 1e-300))
                gp = ExactGP(kz, noise=Parameter(0.5), replication="auto")
                zbar = float(np.mean(z))
                gp.set_data(self._X, z - zbar)
            res = maximize(gp.objective, gp.parameters(), restarts=restarts, seed=rng,
                           value_and_grad=gp.value_and_grad)
            self._z_results.append(res)
            gp.fit_posterior()
            lp = gp.predict(Xu)
            sr2[:, j] = np.exp(lp.mean + zbar + 0.5 * lp.var)
            self._zgps.append(gp)
            self._zbar.append(zbar)
        return sr2

    # ------------------------------------------------------- step 4: the GP of f
    def _white_problem(self, j: int, sr2_u: np.ndarray) -> tuple[dict[str, Any], float]:
        """``ExactGP.set_data`` arguments of output j, white correlation, and the kernel-free part of
        the log likelihood (``sr2_u`` (n,) sigma_r^2 at the unique inputs): per sample the
        noise variance ``lam = nugget + sigma_r^2 / std^2`` (standardised units); on the unique
        inputs with the replicate statistics (``replication: auto``, thesis 6.110-6.112) or on all
        N samples (``replication: off``, or a kernel with index-dependent terms)."""
        ys = (self._Y[:, j] - self._y_mean[j]) / self._y_std[j]
        lam = self.model.nugget + sr2_u / self._y_std[j] ** 2
        reps = self._reps
        if self._unique_path:
            ybar, ss = replicate_statistics(ys, reps)
            a = self._a_u
            c = replicated_lml_offset(ss, a, lam)
            return {"X": reps.unique, "y": ybar, "noise_var": lam / a}, c
        return {"X": self._X, "y": ys, "noise_var": lam[reps.inverse]}, 0.0

    def _fit_mean_white(self, sr2_u: np.ndarray, hom: GPPolicy, rng: np.random.Generator) -> None:
        """Step 4, white correlation: per output, the GP of f under the noise ``sigma_r^2 +
        nugget``, its hyperparameters re-optimised in every iteration from where the previous
        iteration (the first: the standard GP of step 1, which made the restarts) left them."""
        if not self.gps:
            self.gps = [ExactGP(g.kernel.copy(), noise=None, replication="off") for g in hom.gps]
            self._mean_results = [None] * len(self.gps)
        self._lml_offset = []
        for j, gp in enumerate(self.gps):
            data, offset = self._white_problem(j, sr2_u[:, j])
            gp.set_data(**data)
            if self.optimize:
                self._mean_results[j] = maximize(gp.objective, gp.parameters(), restarts=0, seed=rng,
                                                 maxiter=self.maxiter, value_and_grad=gp.value_and_grad)
            gp.fit_posterior()
            self._lml_offset.append(offset)

    def _correlated_problem(self, j: int, sr2: np.ndarray) -> dict[str, Any]:
        """:meth:`CorrelatedNoiseGP.set_problem` arguments of output j, SE correlation (``sr2`` (N,)
        sigma_r^2 at the samples).

        When every demonstration has the same input grid (e.g. after alignment), the noise of each
        of the K demonstrations is the same block ``S = K_r,grid``, and the GP on all N samples is
        computed exactly on the grid (``O(n^3)`` instead of ``O(N^3)``): target the mean over
        demonstrations, plus the within-demonstration scatter in the likelihood. Otherwise the full
        N x N matrix, correlated within each demonstration.
        """
        corr, X = self.model.correlation, self._X
        ys = (self._Y[:, j] - self._y_mean[j]) / self._y_std[j]
        s = np.sqrt(sr2) / self._y_std[j]
        grid = _shared_grid(X, self._groups)
        if grid is not None:
            Xg, sg, Yk = X[grid[0]], s[grid[0]], ys[grid]
            K = grid.shape[0]
            ybar = Yk.mean(axis=0)
            S = sg[:, None] * sg[None, :] * corr(Xg)
            return {"X": Xg, "y": ybar, "noise_cov": S / K, "scale": K, "offset": _deviation_term(S, Yk - ybar)}
        same = self._groups[:, None] == self._groups[None, :]
        return {"X": X, "y": ys, "noise_cov": s[:, None] * s[None, :] * corr(X) * same}

    def _fit_mean_correlated(self, sr2: np.ndarray, hom: GPPolicy, rng: np.random.Generator) -> None:
        """Step 4, SE correlation (``sr2`` (N, m) sigma_r^2 at the samples): the hyperparameters of f and the white noise are fitted in the
        first iteration only, from the standard GP's kernel and from the given kernel (the
        likelihood is multimodal: a vanishing lengthscale can be a local optimum), each with the
        policy's restarts; later iterations refactorise with the new task noise."""
        if self.gps:
            for j, gp in enumerate(self.gps):
                gp.set_problem(**self._correlated_problem(j, sr2[:, j]))
                gp.fit_posterior()
            return
        for j in range(self._Y.shape[1]):
            problem = self._correlated_problem(j, sr2[:, j])
            cands, values = [], []
            for start in (hom.gps[j].kernel, self.base.kernel):
                cand = CorrelatedNoiseGP(start.copy(), self._new_noise(self.base.noise))
                cand.set_problem(**problem)
                if self.optimize:
                    cand.result = maximize(cand.objective, cand.parameters(), restarts=self.restarts, seed=rng,
                                           maxiter=self.maxiter)
                cand.fit_posterior()
                with torch.no_grad():
                    values.append(float(cand.objective()))
                cands.append(cand)
                if not self.optimize:
                    break
            best = int(np.argmax(values))
            gp = cands[best]
            if self.optimize:  # the convergence of the kept fit, the starts of both
                gp.result = combine_results([c.result for c in cands], best)
            self.gps.append(gp)

    def _check_task_variance(self, where: str) -> None:
        """A restored log-variance model must give task variances (6.56) that are finite and > 0 at
        the training inputs and under its prior (far from them): a :class:`DataError` naming the
        file otherwise (e.g. edited ``z_y_j`` or ``z_mean``, which would predict infinite variances)."""
        from lfdkit.errors import DataError

        Xu = self._reps.unique
        mz, vz = self.log_task_variance(Xu)
        with torch.no_grad():
            prior = np.array([[zbar + 0.5 * float(gp.kernel.Kdiag(torch.as_tensor(Xu[:1])).max())]
                              for zbar, gp in zip(self._zbar, self._zgps)])
        with np.errstate(all="ignore"):
            tv = np.exp(np.concatenate([(mz + 0.5 * vz).reshape(-1), prior.reshape(-1)]))
        if not (np.isfinite(tv).all() and (tv > 0).all()):
            raise DataError(f"{where}: the saved log-variance GPs ('z_X_j', 'z_y_j', 'z_raw_kernel_j', 'z_mean') "
                            "give task variances that are not finite and > 0")

    def log_marginal_likelihood(self, output: int | None = None) -> float:
        """The log likelihood of all N training samples under the fitted model of f and task noise
        (standardised units), summed over the outputs or of one ``output``."""
        def one(j: int) -> float:
            offset = self._lml_offset[j] if self.model.correlation.is_white else 0.0
            return float(self.gps[j].log_marginal_likelihood()) + offset

        with torch.no_grad():
            return one(output) if output is not None else float(sum(one(j) for j in range(len(self.gps))))

    # ------------------------------------------------------------------ predict
    def log_task_variance(self, Xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n*, m) mean and variance of the z-GP posterior of log sigma_r^2 at Xs (n*, d)."""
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

    def _predict_gauss(self, Xs: np.ndarray, full_cov: bool = False,
                       log_var: tuple[np.ndarray, np.ndarray] | None = None) -> Prediction:
        """The Gaussian predictive (6.41)-(6.42) at checked inputs Xs (n*, d), data units."""
        mz, vz = self.log_task_variance(Xs) if log_var is None else log_var
        sr2 = np.exp(mz + 0.5 * vz)
        white_corr = self.model.correlation.is_white
        ns, m = Xs.shape[0], len(self.gps)
        mean, lvar, nvar, wvar, wnoise = (np.empty((ns, m)) for _ in range(5))
        lcov = np.empty((m, ns, ns)) if full_cov else None
        C = None if white_corr or not full_cov else self.model.correlation(Xs)
        for j, gp in enumerate(self.gps):
            s2 = self._y_std[j] ** 2
            lp = gp.predict(Xs, full_cov=full_cov)
            mean[:, j] = lp.mean * self._y_std[j] + self._y_mean[j]
            lvar[:, j] = lp.var * s2
            white = (self.model.nugget if white_corr else float(gp.noise.numpy())) * s2
            nvar[:, j] = sr2[:, j] + white
            wnoise[:, j] = white
            if lcov is not None and lp.cov is not None:
                lcov[j] = lp.cov * s2
            # with the SE correlation the task noise sigma_r^2 is smooth (via-points condition it)
            wvar[:, j] = (nvar[:, j] if white_corr else white) + white_kernel_var(gp.kernel, Xs) * s2
        cov = None
        if lcov is not None:
            cov = add_noise_diag(lcov, nvar if white_corr else wnoise)
            if C is not None:
                for j in range(m):
                    sd = np.sqrt(sr2[:, j])
                    cov[j] += sd[:, None] * sd[None, :] * C
        return Prediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, cov=cov, latent_cov=lcov,
                          white_var=wvar)

    def predict(self, Xs: np.ndarray, full_cov: bool = False) -> HeteroscedasticPrediction:
        """Predictive distribution of the policy (6.41)-(6.42) at Xs (n*, d) (or a mapping name ->
        values, encoded with the ``input_schema``).

        ``var``/``cov`` include the task uncertainty; ``latent_var``/``latent_cov`` are the
        uncertainty of the mean alone (Sigma* of 6.39); ``task_var`` is sigma_r^2(x*).
        With ``predictive="student_t"``, ``dof`` and ``scale`` describe the per-point Student-t.
        """
        Xs, _ = self._query(Xs)
        mz, vz = self.log_task_variance(Xs)
        g = self._predict_gauss(Xs, full_cov, (mz, vz))
        task_var = np.exp(mz + 0.5 * vz)
        dof = scale = None
        s2z = vz
        a_u = self._a_u
        mode, _ = predictive_choice(a_u, self.model.predictive, self.model.dof)
        if mode == "student_t":
            Xu = self._reps.unique
            near = np.argmin(np.sum((Xs[:, None, :] - Xu[None, :, :]) ** 2, 2), 1)
            a = np.broadcast_to(a_u[near][:, None], mz.shape)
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

    def to_spec(self) -> dict:
        spec = self.base.to_spec()
        spec["uncertainty"] = self.model.to_spec()
        return spec

    def copy(self) -> "HeteroscedasticGPPolicy":
        return copy.deepcopy(self)

    # ----------------------------------------------------------- save/load
    def save(self, directory: Any) -> Any:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle); :func:`lfdkit.load_policy` reads them.

        Saved: the training data, the log-variance data and the fitted hyperparameters (exact raw
        values), so that the reloaded policy predicts the same without re-running Algorithm 4.
        The layout is the one of earlier lfdkit versions (``nu_u`` is no longer written: it is
        ``max(a_u - 1, 1)``), so their saved policies load.
        """
        from lfdkit.persist import write_policy

        arrays = self._data_arrays(groups=self._groups, a_u=self._a_u, sr2_train=self._sr2_train)
        outputs = []
        for j, (gp, zgp) in enumerate(zip(self.gps, self._zgps)):
            arrays[f"z_X_{j}"] = zgp.X.numpy()
            arrays[f"z_y_{j}"] = zgp.y.numpy()
            arrays[f"z_raw_kernel_{j}"] = pack_raw(p for _, p in zgp.kernel.named_parameters())
            if zgp.noise_var is not None:
                arrays[f"z_noise_var_{j}"] = zgp.noise_var.numpy()
            if zgp.noise is not None:
                arrays[f"z_raw_noise_{j}"] = zgp.noise.get_raw()
            arrays[f"f_raw_kernel_{j}"] = pack_raw(p for _, p in gp.kernel.named_parameters())
            if gp.noise is not None:
                arrays[f"f_raw_noise_{j}"] = gp.noise.get_raw()
            outputs.append({"kernel": gp.kernel.to_spec(), "z_kernel": zgp.kernel.to_spec(), "z_mean": self._zbar[j]})
        meta = {"policy": self.to_spec(), "outputs": outputs,
                "shapes": {"N": int(self._X.shape[0]), "input_dim": self.input_dim, "output_dim": self.output_dim},
                "fit_info": self._fit_info_json()}
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict, arrays: dict, build_kernel: Any) -> None:
        """Restore a fitted state written by :meth:`save` (called by ``lfdkit.load_policy``, which
        has checked X, Y, the standardisation and ``outputs`` against each other; a missing entry
        or a raw vector of the wrong length is a :class:`DataError` naming the file)."""
        from lfdkit.errors import DataError
        from lfdkit.persist import saved_raw

        def params(kernel: Any) -> list:
            return [p for _, p in kernel.named_parameters()]

        self._load_data(arrays)
        X, Y = self._X, self._Y
        if Y.ndim != 2 or len(meta["outputs"]) != Y.shape[1]:
            raise DataError(f"'outputs' describes {len(meta['outputs'])} outputs, Y has shape {Y.shape}")
        if np.shape(arrays["groups"]) != (X.shape[0],) or np.shape(arrays["sr2_train"]) != (X.shape[0], Y.shape[1]):
            raise DataError(f"the arrays 'groups' {np.shape(arrays['groups'])} / 'sr2_train' "
                            f"{np.shape(arrays['sr2_train'])} must have shape ({X.shape[0]},) / {Y.shape}")
        self._groups = np.asarray(arrays["groups"])
        self._reps = reps = find_replicates(X)
        where = getattr(arrays, "source", "arrays.npz")
        for key in ("nu_u", "a_u"):  # per unique input: counts >= 1 (nu_u: written by earlier versions)
            if key not in arrays and key == "nu_u":
                continue
            c = np.asarray(arrays[key], dtype=np.float64)
            if c.shape != (reps.n,) or not (np.isfinite(c).all() and (c >= 1).all()):
                raise DataError(f"{where}: array {key!r} must hold {reps.n} counts >= 1 (one per unique input "
                                f"of 'X'), got shape {c.shape}")
        if not np.array_equal(np.asarray(arrays["a_u"], dtype=np.float64), reps.counts):
            raise DataError(f"{where}: array 'a_u' must hold the replicate counts of the unique inputs of 'X' "
                            f"(one per unique input), got other counts")
        sr2 = np.asarray(arrays["sr2_train"], dtype=np.float64)
        if not (np.isfinite(sr2).all() and (sr2 > 0).all()):
            raise DataError(f"{getattr(arrays, 'source', 'arrays.npz')}: array 'sr2_train' (task variances) "
                            "must be finite and > 0")
        self._sr2_train = sr2
        self._zgps, self._zbar = [], []
        for j, out in enumerate(meta["outputs"]):
            kz = build_kernel(out["z_kernel"])
            unpack_raw(params(kz), saved_raw(arrays, f"z_raw_kernel_{j}", params(kz)))
            noise = None
            if f"z_raw_noise_{j}" in arrays:
                noise = Parameter(0.5)
                noise.set_raw(saved_raw(arrays, f"z_raw_noise_{j}", [noise]))
            gp = ExactGP(kz, noise=noise, replication="off" if noise is None else "auto")
            gp.set_data(arrays[f"z_X_{j}"], arrays[f"z_y_{j}"], noise_var=arrays.get(f"z_noise_var_{j}"))
            gp.fit_posterior()
            self._zgps.append(gp)
            self._zbar.append(float(out["z_mean"]))
        self._check_task_variance(where)
        white = self.model.correlation.is_white
        rep_row = np.empty(reps.n, dtype=np.int64)
        rep_row[reps.inverse] = np.arange(X.shape[0])  # one sample of each unique input
        self.gps, self._mean_results, self._lml_offset = [], [], []
        for j, out in enumerate(meta["outputs"]):
            k = build_kernel(out["kernel"])
            unpack_raw(params(k), saved_raw(arrays, f"f_raw_kernel_{j}", params(k)))
            if white:
                gp = ExactGP(k, noise=None, replication="off")
                data, offset = self._white_problem(j, sr2[rep_row, j])
                gp.set_data(**data)
                self._lml_offset.append(offset)
            else:
                noise = self._new_noise(self.base.noise)
                noise.set_raw(saved_raw(arrays, f"f_raw_noise_{j}", [noise]))
                gp = CorrelatedNoiseGP(k, noise)
                gp.set_problem(**self._correlated_problem(j, sr2[:, j]))
            gp.fit_posterior()
            self.gps.append(gp)
        self.fit_info = dict(meta.get("fit_info", {}))
        self.fit_info.update(self._predictive_info())  # what predict() uses (also for older saves)
