"""Kernelized movement primitives (thesis 4.4; Huang et al. 2019), numerics only.

A KMP is fitted to a *reference* trajectory distribution: N inputs ``x_i`` with Gaussian
outputs ``N(mu_i, Sigma_i)`` (D outputs each), usually obtained by GMR on the demonstrations
(thesis 4.61; :func:`gmr_reference`). With the matrix-valued kernel ``k(x, x') I_D`` (4.68):

* mean (4.69): ``mu* = K* (K + lambda_mu Sigma)^-1 mu``;
* covariance (4.71): ``Sigma* = N / lambda_Sigma (k(x*, x*) I - K* (K + lambda_Sigma Sigma)^-1 K*^T)``;

where ``K`` (ND x ND) holds the blocks ``k(x_i, x_j) I_D``, ``K*`` the blocks ``k(x*, x_i) I_D``
and ``Sigma`` is block diagonal with the ``Sigma_i``. Via-points (4.72-4.73) extend the reference
with ``(x_v, mu_v, Sigma_v)``; superposition (4.76-4.80) replaces each reference point by the
product of the candidates' Gaussians with covariances divided by their priorities.

Blocks are ordered point-major: entry ``i * D + d`` is output ``d`` at reference point ``i``.
Linear systems are solved by Cholesky with jitter (``scipy.linalg.cho_factor``), never ``inv``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

#: a scalar kernel: (n1, d), (n2, d) -> (n1, n2)
ScalarKernel = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _cholesky(A: np.ndarray) -> tuple[np.ndarray, bool]:
    """Cholesky factor of the symmetric positive definite ``A``, adding jitter if needed."""
    A = 0.5 * (A + A.T)
    scale = float(np.mean(np.diag(A))) or 1.0
    for jitter in (0.0, 1e-12, 1e-10, 1e-8, 1e-6):
        try:
            return cho_factor(A + jitter * scale * np.eye(len(A)), lower=True)
        except np.linalg.LinAlgError:
            continue
    raise np.linalg.LinAlgError("KMP: K + lambda Sigma is not positive definite even with jitter")


def _block_kernel(k: np.ndarray, D: int) -> np.ndarray:
    """``k`` (n1, n2) -> the (n1 D, n2 D) matrix of blocks ``k_ij I_D`` (point-major)."""
    return np.kron(k, np.eye(D))


def _block_diag(S: np.ndarray) -> np.ndarray:
    """(N, D, D) -> (N D, N D) block diagonal."""
    N, D, _ = S.shape
    out = np.zeros((N * D, N * D))
    for i in range(N):
        out[i * D:(i + 1) * D, i * D:(i + 1) * D] = S[i]
    return out


@dataclass(frozen=True)
class Reference:
    """A reference trajectory distribution: inputs ``x`` (N, d), means ``mu`` (N, D) and
    covariances ``Sigma`` (N, D, D), symmetric positive definite."""

    x: np.ndarray
    mu: np.ndarray
    Sigma: np.ndarray

    def __post_init__(self) -> None:
        x = np.atleast_2d(np.asarray(self.x, dtype=np.float64))
        if x.shape[0] == 1 and np.asarray(self.x).ndim == 1:
            x = x.T
        mu = np.asarray(self.mu, dtype=np.float64)
        S = np.asarray(self.Sigma, dtype=np.float64)
        if mu.ndim != 2 or S.shape != (mu.shape[0], mu.shape[1], mu.shape[1]) or x.shape[0] != mu.shape[0]:
            raise ValueError(f"reference shapes do not agree: x {x.shape}, mu {mu.shape}, Sigma {S.shape}")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "Sigma", S)

    def extended(self, other: "Reference") -> "Reference":
        """This reference with ``other``'s points appended (via-points, thesis 4.73)."""
        return Reference(np.vstack([self.x, other.x]), np.vstack([self.mu, other.mu]),
                         np.concatenate([self.Sigma, other.Sigma]))


def superpose(references: Sequence[Reference], priorities: np.ndarray) -> Reference:
    """The superposed reference (thesis 4.79-4.80): at each point the product of the
    candidates' Gaussians ``N(mu_l, Sigma_l / gamma_l)``.

    ``references``: L references on the same inputs; ``priorities`` (N, L) in [0, 1], each
    row summing to 1 (a candidate with priority 0 at a point does not take part there)."""
    L = len(references)
    gam = np.asarray(priorities, dtype=np.float64)
    x = references[0].x
    N, D = references[0].mu.shape
    if gam.shape != (N, L) or np.any(gam < 0) or np.any(gam > 1) or not np.allclose(gam.sum(axis=1), 1.0):
        raise ValueError(f"priorities must be (N, L) = ({N}, {L}) in [0, 1] with rows summing to 1")
    for r in references[1:]:
        if r.x.shape != x.shape or not np.allclose(r.x, x):
            raise ValueError("superposed references must share their inputs")
    mu = np.empty((N, D))
    S = np.empty((N, D, D))
    for i in range(N):
        prec = np.zeros((D, D))
        info = np.zeros(D)
        for r, g in zip(references, gam[i]):
            if g == 0:
                continue
            P = g * np.linalg.solve(r.Sigma[i], np.eye(D))  # (Sigma / gamma)^-1
            prec += P
            info += P @ r.mu[i]
        c = _cholesky(prec)
        S[i] = cho_solve(c, np.eye(D))
        mu[i] = cho_solve(c, info)
    return Reference(x, mu, 0.5 * (S + S.transpose(0, 2, 1)))


@dataclass
class KMP:
    """A fitted kernelized movement primitive on ``reference`` with scalar kernel ``kernel``."""

    reference: Reference
    kernel: ScalarKernel
    lambda_mean: float = 1.0
    lambda_cov: float = 1.0

    def __post_init__(self) -> None:
        if not (self.lambda_mean > 0 and self.lambda_cov > 0):
            raise ValueError("KMP: lambda_mean and lambda_cov must be > 0")
        ref = self.reference
        N, D = ref.mu.shape
        K = _block_kernel(self.kernel(ref.x, ref.x), D)
        S = _block_diag(ref.Sigma)
        self._mean_weights = cho_solve(_cholesky(K + self.lambda_mean * S), ref.mu.reshape(-1))
        self._cov_factor = _cholesky(K + self.lambda_cov * S)

    @property
    def n_outputs(self) -> int:
        return int(self.reference.mu.shape[1])

    def predict(self, xs: np.ndarray, full_cov: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Mean (n*, D) (4.69) and covariance: (n*, D, D) per query point, or with ``full_cov``
        the joint (n* D, n* D) point-major covariance (4.71)."""
        xs = np.asarray(xs, dtype=np.float64)
        if xs.ndim == 1:
            xs = xs[:, None]
        ref = self.reference
        N, D = ref.mu.shape
        Ks = _block_kernel(self.kernel(xs, ref.x), D)  # (n* D, N D)
        mean = (Ks @ self._mean_weights).reshape(len(xs), D)
        V = cho_solve(self._cov_factor, Ks.T)  # (N D, n* D)
        scale = N / self.lambda_cov
        if full_cov:
            kss = _block_kernel(self.kernel(xs, xs), D)
            cov = scale * (kss - Ks @ V)
            return mean, 0.5 * (cov + cov.T)
        n = len(xs)
        kdiag = np.array([self.kernel(xs[i:i + 1], xs[i:i + 1])[0, 0] for i in range(n)]) if n <= 64 \
            else np.diagonal(self.kernel(xs, xs)).copy()
        # the (D, D) diagonal blocks of Ks V, without forming the (n* D, n* D) product
        KV = np.einsum("iaj,jib->iab", Ks.reshape(n, D, -1), V.reshape(-1, n, D))
        cov = scale * (kdiag[:, None, None] * np.eye(D)[None] - KV)
        return mean, 0.5 * (cov + cov.transpose(0, 2, 1))

    def with_via_points(self, via: Reference) -> "KMP":
        """A new KMP through the via-points ``via`` (the extended reference, thesis 4.73)."""
        return KMP(self.reference.extended(via), self.kernel, self.lambda_mean, self.lambda_cov)


def calibrated_lambda_cov(reference: Reference, kernel: ScalarKernel, lambda_mean: float = 1.0,
                          low: float = 1e-3, high: float = 1e6, steps: int = 60) -> float:
    """The ``lambda_cov`` at which the KMP reproduces its own reference's spread: the mean
    predicted variance at the reference inputs (4.71) equals the mean reference variance.

    The scale ``N / lambda_cov`` of (4.71) depends on the number and density of the reference
    points, so no single value suits every reference; this fixes it from the training data
    alone. A log-spaced search over [low, high], refined by bisection on the log ratio."""
    target = float(np.mean(np.trace(reference.Sigma, axis1=1, axis2=2)))

    def log_ratio(lam: float) -> float:
        _, cov = KMP(reference, kernel, lambda_mean, lam).predict(reference.x)
        return float(np.log(np.mean(np.trace(cov, axis1=1, axis2=2)) / target))

    grid = np.geomspace(low, high, steps)
    values = np.array([log_ratio(g) for g in grid])
    best = int(np.argmin(np.abs(values)))
    sign = np.sign(values)
    crossings = np.flatnonzero(sign[:-1] != sign[1:])
    if crossings.size == 0:
        return float(grid[best])
    a, b = np.log(grid[crossings[0]]), np.log(grid[crossings[0] + 1])
    fa = values[crossings[0]]
    for _ in range(30):
        m = 0.5 * (a + b)
        fm = log_ratio(float(np.exp(m)))
        if np.sign(fm) == np.sign(fa):
            a, fa = m, fm
        else:
            b = m
    return float(np.exp(0.5 * (a + b)))


def gmr_reference(x: np.ndarray, Y: np.ndarray, x_ref: np.ndarray, n_components: int,
                  seed: int = 0, reg: float = 1e-8) -> Reference:
    """The reference distribution by GMR (thesis 4.61): a GMM on ``[x, Y]`` (``x`` (N, 1)
    phases, ``Y`` (N, D)), conditioned on each ``x_ref`` and moment-matched to one Gaussian.

    ``reg`` (relative to each output's variance) keeps every covariance positive definite."""
    from lfdkit_baselines.gmr_model import GMRModel

    model = GMRModel.fit(x, Y, n_components=n_components, seed=seed)
    mu, S = model.predict(x_ref)
    floor = reg * np.var(Y, axis=0).clip(min=1e-300)
    S = S + np.einsum("d,de->de", floor, np.eye(Y.shape[1]))[None]
    return Reference(np.asarray(x_ref, dtype=np.float64).reshape(-1, 1), mu, S)


def se_kernel(lengthscale: float) -> ScalarKernel:
    """The Gaussian (SE) kernel ``exp(-|x - x'|^2 / (2 l^2))`` of the KMP paper."""
    def k(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
        return np.exp(-0.5 * d2 / lengthscale ** 2)

    return k
