"""Online adaptation MSPE (6.114): closed form on a stub policy, and the door target (ratio >= 10)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import lfdkit
from lfdkit.adaptation.online import online_adaptation_mspe
from lfdkit.policies.gp import Prediction


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


class StubPolicy:
    """A fixed Gaussian process over phase: mean 0, cov = SE(0.3) + 1e-4 I, one output."""

    def predict(self, X, full_cov=False):
        s = np.asarray(X, float)[:, 0]
        C = np.exp(-0.5 * (s[:, None] - s[None, :]) ** 2 / 0.3 ** 2) + 1e-4 * np.eye(s.size)
        mean = np.zeros((s.size, 1))
        var = np.diag(C)[:, None]
        return Prediction(mean=mean, var=var, latent_var=var, noise_var=0 * var, cov=C[None], latent_cov=C[None])


def test_mspe_against_direct_conditioning():
    s = np.linspace(0, 1, 30)
    truth = (0.5 * np.sin(3 * s))[:, None]
    r = online_adaptation_mspe(StubPolicy(), s, truth, step=10, variance=1e-4, snapshots=1)
    C = StubPolicy().predict(s[:, None], full_cov=True).cov[0]
    np.testing.assert_allclose(r["mspe_prior"], truth[:, 0] ** 2 + np.diag(C))
    # at k = 10: condition on samples 0..9
    o, rest = np.arange(10), np.arange(10, 30)
    A = C[np.ix_(o, o)] + 1e-4 * np.eye(10)
    mu = C[np.ix_(rest, o)] @ np.linalg.solve(A, truth[o, 0])
    V = C[np.ix_(rest, rest)] - C[np.ix_(rest, o)] @ np.linalg.solve(A, C[np.ix_(o, rest)])
    pointwise = (mu - truth[rest, 0]) ** 2 + np.diag(V)
    np.testing.assert_allclose(r["mspe_adaptive"][10:20], pointwise[:10], rtol=1e-8)
    assert r["mspe_rest_adaptive"][0] == pytest.approx(pointwise.mean())
    np.testing.assert_array_equal(r["steps"], [10, 20])
    np.testing.assert_allclose(r["mspe_adaptive"][:10], r["mspe_prior"][:10])
    assert r["final_prior"] == pytest.approx(r["mspe_prior"][20:].mean())
    assert r["ratio"] == pytest.approx(r["final_prior"] / r["final_adaptive"])
    assert len(r["snapshots"]) == 1


def test_door_online_adaptation_reaches_the_target():
    """Door task, learning part (issue 4 item 6), small: 3 radii x 2 demos, DTW on the TCI,
    heteroscedastic GP over phase with SE-correlated task uncertainty, held-out radius 0.65."""
    from lfdkit.alignment.align import DTWAligner
    from lfdkit.data.demonstration import Dataset
    from lfdkit.data.synthetic_door import DoorTeacher, synthetic_doors

    outs = ["x", "z", "theta"]
    demos = synthetic_doors(seed=0, samples=120)
    held = DoorTeacher(radii=(0.65,), demos_per_radius=1, seed=5, samples=120).load()[0]
    aligned = DTWAligner(distance="tci", n_samples=40).align(demos + [held], outs)
    train, test = Dataset(aligned[:-1]), aligned[-1]
    X, Y = train.design(["phase"], outs)
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.2}, "restarts": 0,
                                  "uncertainty": {"type": "heteroscedastic", "max_iter": 5,
                                                  "correlation": {"type": "se", "lengthscale": 0.3}}})
    pol.fit(X, Y, groups=train.groups())
    # the mean is a smooth function (the white noise is learnt apart), the loop converges
    assert pol.fit_info["converged"]
    assert all(float(gp.kernel.lengthscale.numpy()) > 0.02 for gp in pol.gps)
    mean0 = pol.predict(np.array([[0.0]])).mean[0]
    np.testing.assert_allclose(mean0, 0.0, atol=0.02)  # every demonstration starts at the grasp
    truth = np.column_stack([test[c] for c in outs])
    r = online_adaptation_mspe(pol, test.phase, truth, step=2)
    assert r["ratio"] >= 10.0
    assert np.all(np.isfinite(r["mspe_adaptive"]))
