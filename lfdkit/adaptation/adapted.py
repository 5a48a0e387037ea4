"""What every adapted policy (via-points, products) shares: it is fitted by construction,
``policy(Xs)`` is its mean, and its predictive has no task/latent split left."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfdkit.policies.gp import Prediction


class AdaptedPolicy:
    """Base of the policies the adaptation operators return (never refitted)."""

    @property
    def is_fitted(self) -> bool:
        return True

    def predict(self, Xs: Any, full_cov: bool = False) -> Prediction:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, Xs: Any) -> np.ndarray:
        return self.predict(Xs).mean

    @staticmethod
    def _prediction(mean: np.ndarray, var: np.ndarray, cov: np.ndarray | None) -> Prediction:
        """The adapted predictive ``(n, m)`` mean / variance, ``(m, n, n)`` covariance or None:
        after adaptation the split into latent and task uncertainty no longer applies, so the
        latent parts repeat the totals and the noise parts are zero."""
        return Prediction(mean=mean, var=var, latent_var=var.copy(), noise_var=np.zeros_like(var),
                          cov=cov, latent_cov=None if cov is None else cov.copy())
