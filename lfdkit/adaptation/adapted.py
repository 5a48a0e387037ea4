"""What every adapted policy (via-points, products) shares: it is fitted by construction,
``policy(Xs)`` is its mean, and its predictive is split into a smooth part (``latent_*``) and a
white part (``noise_var`` = ``white_var``) only: the latent/task split no longer applies."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfdkit.policies.gp import Prediction


class AdaptedPolicy:
    """Base of the policies the adaptation operators return (never refitted)."""

    #: the adapted predictive has a variance (lfdkit.contracts.Policy); every operator here
    #: combines Gaussian predictives
    predicts_variance = True
    #: adapted policies are conditioned again by the via-point operator
    native_via_points = False
    #: typed inputs: those of the policy adapted (set by each operator)
    input_schema: Any = None

    @property
    def is_fitted(self) -> bool:
        return True

    def predict(self, Xs: Any, full_cov: bool = False) -> Prediction:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, Xs: Any) -> np.ndarray:
        return self.predict(Xs).mean

    @staticmethod
    def _prediction(mean: np.ndarray, var: np.ndarray, cov: np.ndarray | None,
                    white_var: np.ndarray | None = None) -> Prediction:
        """The adapted predictive from its ``(n, m)`` mean and smooth variance ``var``, ``(m, n, n)``
        smooth covariance or None, and the ``(n, m)`` white variance kept from the policy it
        adapts (None: none; see :mod:`lfdkit.adaptation.via_points`). The latent parts hold the
        smooth part (after adaptation it mixes the latent function and any correlated task
        noise), ``noise_var`` and ``white_var`` the white part; ``var``/``cov`` are their sums."""
        white = np.zeros_like(var) if white_var is None else np.asarray(white_var, dtype=np.float64)
        total_cov = None
        if cov is not None:
            total_cov = cov.copy()
            idx = np.arange(cov.shape[1])
            total_cov[:, idx, idx] += white.T
        return Prediction(mean=mean, var=var + white, latent_var=var.copy(), noise_var=white.copy(),
                          cov=total_cov, latent_cov=None if cov is None else cov.copy(), white_var=white.copy())
