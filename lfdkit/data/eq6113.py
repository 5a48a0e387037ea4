"""The synthetic task of thesis eq. (6.113) (section 6.5, replication example), one reading.

The extracted text of (6.113) is garbled (a two-dimensional layout flattened into lines). Its
tokens, in extraction order, are ``y(x) = 5 sin`` ``4pi`` ``pi`` ``x -`` ``10`` ``4`` (the
argument ``4 pi x / 10 - pi / 4`` between big parentheses), ``exp(-0.3x)`` ``+N(`` ``0 ,``
``1 + exp(-0.5x)`` (a fraction whose bar is on the line of ``+N(``), then ``0.5`` over
``1 + exp((-x + 5) / 2)`` inside the normal, and "the second term represents the input-dependent
uncertainty". The reading that uses every token exactly once, and the one lfdkit uses wherever
(6.113) appears (``tests/uncertainty/test_heteroscedastic.py``, ``benchmarks/replication.py``):

    y(x) = 5 sin(0.4 pi x - pi / 4) exp(-0.3 x) / (1 + exp(-0.5 x))  +  eps,
    eps ~ N(0, 0.5 / (1 + exp((5 - x) / 2)))

with the second argument of ``N`` a *variance* (the thesis writes ``N(mu, Sigma)`` with a
covariance, e.g. (6.52)): the noise standard deviation rises smoothly from 0.19 at ``x = 0`` to
0.68 at ``x = 10`` (0.5 at ``x = 5``). The thesis samples N = 1969 points at n = 40 unique
inputs on ``[0, 10]``; the replication pattern is left to the caller.

Units: none (a one-dimensional input ``x``, a scalar output ``y``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["eq6113_mean", "eq6113_noise_sd", "eq6113_noise_var", "eq6113_sample"]


def eq6113_mean(x: np.ndarray) -> np.ndarray:
    """Noise-free output of (6.113) at ``x`` (any shape): ``5 sin(0.4 pi x - pi/4) e^{-0.3x} / (1 + e^{-0.5x})``."""
    x = np.asarray(x, dtype=np.float64)
    return 5.0 * np.sin(0.4 * np.pi * x - np.pi / 4) * np.exp(-0.3 * x) / (1.0 + np.exp(-0.5 * x))


def eq6113_noise_var(x: np.ndarray) -> np.ndarray:
    """Noise variance of (6.113) at ``x`` (any shape): ``0.5 / (1 + e^{(5 - x)/2})``."""
    x = np.asarray(x, dtype=np.float64)
    return 0.5 / (1.0 + np.exp((5.0 - x) / 2.0))


def eq6113_noise_sd(x: np.ndarray) -> np.ndarray:
    """Noise standard deviation of (6.113) at ``x``: the square root of :func:`eq6113_noise_var`."""
    return np.sqrt(eq6113_noise_var(x))


def eq6113_sample(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One noisy draw of (6.113) per entry of ``x`` (any shape; same shape out), from ``rng``."""
    x = np.asarray(x, dtype=np.float64)
    return eq6113_mean(x) + eq6113_noise_sd(x) * rng.standard_normal(x.shape)
