"""Expected reduction of integrated predictive variance from one more demonstration (numerics).

A GP policy's posterior covariance after observing ``y`` at new inputs ``X_c`` does not depend
on the values observed (hyperparameters fixed), so the benefit of a demonstration at a
candidate setting is known before it is made. With the current posterior over the region of
interest ``R`` and the candidate's inputs ``C`` (the latent, i.e. learnable, part ``S`` and the
observation noise ``N_c`` at ``C``, both from the policy's own predictive), the posterior
covariance after the demonstration is ``S_RR - S_RC (S_CC + N_c)^-1 S_CR``: the predictive
covariance (thesis 6.99; with the noise at the new inputs, 6.102) of the current posterior
conditioned once more, which equals refitting with ``C`` added to the training inputs (checked
against scikit-learn in tests/active/test_active_variance.py). The reduction of the variance at
each region point is therefore the diagonal of ``S_RC (S_CC + N_c)^-1 S_CR``; the noise is not
reducible and is left out of the current variance. Thesis ch. 10 ("Interactive Learning") asks
for a robot that knows when to request a demonstration; this is the criterion lfdkit uses.

The score of a candidate is the *integrated variance reduction* (IVR): the mean over the
region points of that reduction, as a fraction of the mean current variance, averaged over the
outputs (a fraction, so outputs in different units weigh alike). Cholesky with jitter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from lfdkit.gp.linalg import cho_solve, safe_cholesky


@dataclass(frozen=True)
class Reduction:
    """IVR of one candidate: ``score`` (fraction in [0, 1]), and per output (m,) the mean current
    variance over the region ``current`` and its expected mean reduction ``reduction``."""

    score: float
    current: np.ndarray
    reduction: np.ndarray


def integrated_variance_reduction(latent_cov: np.ndarray, noise_var: np.ndarray, n_region: int) -> Reduction:
    """IVR from a joint prediction over ``[region (R rows); candidate (C rows)]``.

    Args:
        latent_cov: (m, R + C, R + C) covariance of the learnable part, per output.
        noise_var: (R + C, m) observation noise variance (only the candidate rows are used).
        n_region: R, the number of region rows (first in the joint prediction).
    """
    m = latent_cov.shape[0]
    R = n_region
    current = np.empty(m)
    reduction = np.empty(m)
    for j in range(m):
        S = latent_cov[j]
        S_RR_diag = np.diag(S)[:R]
        S_RC = S[:R, R:]
        S_CC = S[R:, R:] + np.diag(noise_var[R:, j])
        L = safe_cholesky(torch.as_tensor(0.5 * (S_CC + S_CC.T), dtype=torch.float64),
                          what=f"candidate covariance of output {j}")
        V = cho_solve(L, torch.as_tensor(S_RC.T, dtype=torch.float64)).numpy()  # (C, R): (S_CC + N_c)^-1 S_CR
        current[j] = float(np.mean(np.maximum(S_RR_diag, 0.0)))
        reduction[j] = float(np.mean(np.maximum(np.einsum("rc,cr->r", S_RC, V), 0.0)))
    frac = np.where(current > 0, reduction / np.where(current > 0, current, 1.0), 0.0)
    return Reduction(float(np.mean(np.clip(frac, 0.0, 1.0))), current, reduction)
