"""Gaussian mixture regression (thesis 4.2.1), numerics only.

The joint density of input and outputs ``[x, y]`` is a GMM fitted by EM with the ``gmr``
package (``gmr.GMM.from_samples``). The prediction at ``x`` is the conditional mixture,
moment-matched to one Gaussian (thesis GMR mean and covariance):

* responsibilities ``h_k(x) ∝ pi_k N(x; mu_k^x, S_k^xx)``;
* per component ``m_k(x) = mu_k^y + S_k^yx (S_k^xx)^-1 (x - mu_k^x)`` and
  ``C_k = S_k^yy - S_k^yx (S_k^xx)^-1 S_k^xy``;
* ``mu(x) = sum_k h_k m_k``, ``Sigma(x) = sum_k h_k (C_k + m_k m_k^T) - mu mu^T``.

This closed form is vectorised over query points; a test checks it against ``gmr``'s own
``GMM.condition``. GMR gives no covariance *between* two query inputs, so it has no joint
predictive and no via-point conditioning (the thesis: adapting a GMM to via-points means
re-estimating it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp


@dataclass(frozen=True)
class GMRModel:
    """A GMM on ``[x (d_in), y (D)]``: ``priors`` (K,), ``means`` (K, d_in + D),
    ``covariances`` (K, d_in + D, d_in + D)."""

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    n_inputs: int = 1

    @classmethod
    def fit(cls, x: np.ndarray, Y: np.ndarray, n_components: int, seed: int = 0,
            reg: float = 1e-6) -> "GMRModel":
        """EM on the samples ``[x, Y]`` (``gmr``, k-means++ initialisation, fixed ``seed``).

        ``reg`` (relative to each column's variance) is added to every covariance's diagonal,
        so that a component on few samples stays positive definite."""
        from gmr import GMM

        x = np.asarray(x, dtype=np.float64).reshape(len(Y), -1)
        Z = np.column_stack([x, np.asarray(Y, dtype=np.float64)])
        if n_components > len(Z):
            raise ValueError(f"gmr: {n_components} components for {len(Z)} samples")
        gmm = GMM(n_components=n_components, random_state=np.random.RandomState(seed))
        gmm.from_samples(Z, init_params="kmeans++")
        cov = np.asarray(gmm.covariances, dtype=np.float64)
        cov = cov + reg * np.diag(np.var(Z, axis=0).clip(min=1e-300))[None]
        return cls(np.asarray(gmm.priors, dtype=np.float64), np.asarray(gmm.means, dtype=np.float64),
                   cov, x.shape[1])

    @property
    def n_outputs(self) -> int:
        return int(self.means.shape[1] - self.n_inputs)

    def predict(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean (n*, D) and covariance (n*, D, D) of y at each query input ``xs`` (n*, d_in)."""
        xs = np.asarray(xs, dtype=np.float64).reshape(-1, self.n_inputs)
        i = self.n_inputs
        mx, my = self.means[:, :i], self.means[:, i:]
        Sxx = self.covariances[:, :i, :i]
        Syx = self.covariances[:, i:, :i]
        Syy = self.covariances[:, i:, i:]
        Lxx = np.linalg.cholesky(Sxx)  # (K, i, i)
        diff = xs[None, :, :] - mx[:, None, :]  # (K, n, i)
        z = np.linalg.solve(Lxx[:, None], diff[..., None])[..., 0]  # (K, n, i)
        logdet = 2 * np.log(np.diagonal(Lxx, axis1=1, axis2=2)).sum(-1)  # (K,)
        logp = (np.log(self.priors)[:, None] - 0.5 * (z ** 2).sum(-1)
                - 0.5 * logdet[:, None] - 0.5 * i * np.log(2 * np.pi))  # (K, n)
        h = np.exp(logp - logsumexp(logp, axis=0, keepdims=True))  # (K, n)
        gain = np.linalg.solve(Sxx, Syx.transpose(0, 2, 1)).transpose(0, 2, 1)  # (K, D, i): S^yx (S^xx)^-1
        m = my[:, None, :] + np.einsum("kdi,kni->knd", gain, diff)  # (K, n, D)
        C = Syy - np.einsum("kdi,kei->kde", gain, Syx)  # (K, D, D)
        mean = np.einsum("kn,knd->nd", h, m)
        second = np.einsum("kn,kde->nde", h, C) + np.einsum("kn,knd,kne->nde", h, m, m)
        cov = second - np.einsum("nd,ne->nde", mean, mean)
        return mean, 0.5 * (cov + cov.transpose(0, 2, 1))
