"""Integer kernels (6.66)-(6.68): warpings against scipy.stats / numpy, the cosine kernel."""

import numpy as np
import pytest
from scipy import stats

import lfdkit
from lfdkit.gp.kernels import SE
from lfdkit.gp.kernels.integer import Cosine, IntegerKernel

I = np.arange(-1, 9, dtype=float)[:, None]


def _warped(k):
    import torch

    with torch.no_grad():
        return k.warp_values(torch.as_tensor(I)).numpy()[:, 0]


def test_cdf_warps_match_scipy():
    se = SE(0.5)
    np.testing.assert_allclose(_warped(IntegerKernel(se, "normal", mean=3.0, std=2.0)), stats.norm(3, 2).cdf(I[:, 0]))
    np.testing.assert_allclose(_warped(IntegerKernel(se, "uniform", low=2, high=6)), stats.uniform(2, 4).cdf(I[:, 0]))
    ln = _warped(IntegerKernel(se, "lognormal", mu=1.0, sigma=0.5))
    np.testing.assert_allclose(ln, stats.lognorm(s=0.5, scale=np.exp(1.0)).cdf(I[:, 0]), atol=1e-15)
    np.testing.assert_allclose(_warped(IntegerKernel(se)), I[:, 0])


def test_piecewise_linear_warp():
    k = IntegerKernel(SE(1.0), "piecewise_linear", knots=[2, 3, 5], increments=[0.5, 3.0])
    F = _warped(k)
    xp, fp = [2, 3, 5], [0, 0.5, 3.5]
    inside = (I[:, 0] >= 2) & (I[:, 0] <= 5)
    np.testing.assert_allclose(F[inside], np.interp(I[inside, 0], xp, fp))
    # linear extension with the end slopes 0.5 and 1.5
    np.testing.assert_allclose(F[I[:, 0] < 2], 0.5 * (I[I[:, 0] < 2, 0] - 2))
    np.testing.assert_allclose(F[I[:, 0] > 5], 3.5 + 1.5 * (I[I[:, 0] > 5, 0] - 5))
    assert np.all(np.diff(F) > 0)  # order preserved


def test_integer_kernel_is_child_on_warped_rounded_values():
    child = SE(0.3, 1.2)
    k = IntegerKernel(child, "normal", mean=4.0, std=1.5)
    x = np.array([[2.2], [3.9], [5.0], [6.4]])
    F = stats.norm(4, 1.5).cdf(np.round(x))
    np.testing.assert_allclose(k(x), child(F), atol=1e-14)
    np.testing.assert_allclose(k.diag(x), np.diag(child(F)))
    assert IntegerKernel(child, round=False)(x)[0, 1] != IntegerKernel(child)(x)[0, 1]


def test_cosine_kernel():
    k = Cosine(beta=2.0, variance=1.5)
    x = np.linspace(0, 1, 7)[:, None]
    np.testing.assert_allclose(k(x), 1.5 * np.cos(2.0 * (x - x.T)), atol=1e-14)
    ev = np.linalg.eigvalsh(k(np.random.default_rng(0).uniform(0, 1, (30, 1))))
    assert ev.min() > -1e-10 and np.sum(ev > 1e-8) == 2  # PSD, rank 2 (cos, sin features)
    # on a warping into [0, 1], the smallest correlation is cos(beta)
    kz = IntegerKernel(Cosine(beta=np.pi), "uniform", low=2, high=6)
    K = kz(np.arange(2, 7, dtype=float)[:, None])
    assert K.min() == pytest.approx(-1.0)
    assert Cosine().beta.bounds == (1e-5, np.pi)


@pytest.mark.parametrize("beta", [4.0, [1.0, 3.5]])
def test_cosine_beta_outside_its_default_bound_is_rejected(beta):
    with pytest.raises(ValueError, match=r"cosine kernel: hyperparameter 'beta': initial value .* \[1e-05, 3.14159\]"):
        Cosine(beta=beta)
    with pytest.raises(ValueError, match="'beta'"):
        lfdkit.build("kernel", {"type": "cosine", "beta": beta})
    assert Cosine(beta=np.pi).beta.tolist() == pytest.approx(np.pi)  # the bound itself is allowed
    assert Cosine(beta=4.0, bounds={"beta": (1e-5, 5.0)}).beta.tolist() == pytest.approx(4.0)


def test_specs_build_and_round_trip():
    spec = {"type": "integer", "warp": {"type": "piecewise_linear", "knots": [2, 3, 4], "increments": [1.0, 2.0]},
            "kernel": {"type": "matern", "nu": 2.5, "lengthscale": 2.0}, "fixed": ["increments"], "active_dims": [1]}
    k = lfdkit.build("kernel", spec)
    assert isinstance(k, IntegerKernel) and k.increments.fixed
    assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()
    X = np.array([[0.1, 2], [0.3, 4], [0.2, 3]])
    np.testing.assert_allclose(k(X), k.kernel(np.array([[0.0], [3.0], [1.0]])))
    c = lfdkit.build("kernel", {"type": "cosine", "beta": 1.0})
    assert lfdkit.build("kernel", c.to_spec()).to_spec() == c.to_spec()
    with pytest.raises(lfdkit.errors.SpecError, match="increments"):
        lfdkit.build("kernel", {"type": "integer", "warp": {"type": "piecewise_linear", "knots": [1, 2], "increments": [1, 1]},
                                "kernel": {"type": "se"}})
    with pytest.raises(lfdkit.errors.SpecError, match="high"):
        lfdkit.build("kernel", {"type": "integer", "warp": {"type": "uniform", "low": 3, "high": 1}, "kernel": {"type": "se"}})
