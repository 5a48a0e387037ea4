"""lfdkit.active.variance: the expected integrated variance reduction (IVR) of one more
demonstration equals what a GP refitted with the candidate's inputs added (same hyperparameters)
gives, computed independently with scikit-learn's GaussianProcessRegressor."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as skk

from lfdkit.active.variance import integrated_variance_reduction

LS = np.array([0.2, 0.3])
VAR = 1.7
NOISE = 0.01


def _sk(X: np.ndarray) -> GaussianProcessRegressor:
    """A GP with fixed kernel VAR * SE(LS) and noise NOISE fitted on X (the posterior covariance
    does not depend on the observed values, so any y will do)."""
    kernel = skk.ConstantKernel(VAR, constant_value_bounds="fixed") * skk.RBF(LS, length_scale_bounds="fixed")
    gp = GaussianProcessRegressor(kernel, alpha=NOISE, optimizer=None, normalize_y=False)
    return gp.fit(X, np.sin(X.sum(axis=1)))


def _data(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(0, 1, 30), rng.choice([0.45, 0.85], 30)])
    phase = np.linspace(0, 1, 15)
    XR = np.column_stack([np.tile(phase, 3), np.repeat([0.4, 0.6, 0.9], 15)])
    XC = np.column_stack([np.linspace(0, 1, 12), np.full(12, 0.65)])
    return X, XR, XC


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ivr_equals_the_variance_of_a_refitted_gp(seed: int) -> None:
    X, XR, XC = _data(seed)
    gp = _sk(X)
    _, cov = gp.predict(np.vstack([XR, XC]), return_cov=True)  # latent covariance (alpha not in it)
    noise = np.full((len(XR) + len(XC), 1), NOISE)
    red = integrated_variance_reduction(cov[None], noise, len(XR))
    _, std_now = gp.predict(XR, return_std=True)
    _, std_after = _sk(np.vstack([X, XC])).predict(XR, return_std=True)
    assert red.current[0] == pytest.approx(np.mean(std_now**2), rel=1e-9)
    assert red.current[0] - red.reduction[0] == pytest.approx(np.mean(std_after**2), rel=1e-6, abs=1e-12)
    assert red.score == pytest.approx(1 - np.mean(std_after**2) / np.mean(std_now**2), rel=1e-6)
    assert 0.0 < red.score < 1.0


def test_ivr_per_region_point_and_per_output() -> None:
    """One region point at a time (the reduction at each point, not only the mean), and two
    outputs with different scales: the score is the mean of the two fractions."""
    X, XR, XC = _data(3)
    gp = _sk(X)
    gp2 = _sk(np.vstack([X, XC]))
    for r in (0, 7, 20, 44):
        _, cov = gp.predict(np.vstack([XR[r:r + 1], XC]), return_cov=True)
        two = np.stack([cov, 100.0 * cov])  # output 2: the same GP in units 10x larger
        noise = np.column_stack([np.full(len(XC) + 1, NOISE), np.full(len(XC) + 1, 100.0 * NOISE)])
        red = integrated_variance_reduction(two, noise, 1)
        _, s_after = gp2.predict(XR[r:r + 1], return_std=True)
        assert red.current[0] - red.reduction[0] == pytest.approx(s_after[0] ** 2, rel=1e-6, abs=1e-12)
        assert red.reduction[1] == pytest.approx(100.0 * red.reduction[0], rel=1e-9)
        assert red.score == pytest.approx(red.reduction[0] / red.current[0], rel=1e-9)


def test_a_demonstration_where_there_is_one_already_reduces_little() -> None:
    X, XR, _ = _data(4)
    gp = _sk(X)
    scores = {}
    for radius in (0.45, 0.65):
        XC = np.column_stack([np.linspace(0, 1, 12), np.full(12, radius)])
        _, cov = gp.predict(np.vstack([XR, XC]), return_cov=True)
        scores[radius] = integrated_variance_reduction(cov[None], np.full((len(XR) + 12, 1), NOISE), len(XR)).score
    assert scores[0.65] > 3 * scores[0.45]


def test_noise_free_duplicate_candidate_rows_are_factored_with_jitter() -> None:
    """A candidate with repeated inputs and no noise has a singular covariance: Cholesky with
    jitter still gives the reduction of one observation there."""
    X, XR, _ = _data(5)
    gp = _sk(X)
    XC = np.array([[0.5, 0.65], [0.5, 0.65], [0.5, 0.65]])
    _, cov = gp.predict(np.vstack([XR, XC]), return_cov=True)
    red = integrated_variance_reduction(cov[None], np.zeros((len(XR) + 3, 1)), len(XR))
    _, cov1 = gp.predict(np.vstack([XR, XC[:1]]), return_cov=True)
    one = integrated_variance_reduction(cov1[None], np.zeros((len(XR) + 1, 1)), len(XR))
    assert red.score == pytest.approx(one.score, rel=1e-4)
