"""lfdkit.gp.fastlml / ExactGP.value_and_grad: the closed-form log marginal likelihood and gradient
equal torch's objective and autograd gradient, and the optimiser uses them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels.combination import Sum
from lfdkit.gp.kernels.stationary import SE, Matern, RationalQuadratic
from lfdkit.gp.optimize import maximize
from lfdkit.gp.params import Parameter
from lfdkit.gp.priors import prior_from_spec


def _data(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    X = np.repeat(rng.uniform(0, 1, (15, 2)), 3, axis=0)
    X = np.vstack([X, rng.uniform(0, 1, (6, 2))])  # replicated and single inputs
    y = np.sin(3 * X[:, 0]) + np.cos(2 * X[:, 1]) + 0.1 * rng.standard_normal(len(X))
    return X, y


KERNELS = {
    "se": lambda: SE(0.3, 1.2),
    "matern12": lambda: Matern(0.5, 0.3, 1.1),
    "matern32_ard": lambda: Matern(1.5, [0.3, 0.5], 1.1),
    "matern52_softplus": lambda: Matern(2.5, 0.2, 0.9, transform="softplus"),
    "matern52_ard_fixed_variance": lambda: Matern(2.5, [0.3, 0.4], 0.9, fixed=["variance"]),
    "se_active_dims": lambda: SE(0.3, 1.0, active_dims=[1]),
}


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("replication", ["auto", "off"])
@pytest.mark.parametrize("noise_var", [False, True])
def test_value_and_grad_equals_autograd(name: str, replication: str, noise_var: bool) -> None:
    rng = np.random.default_rng(1)
    X, y = _data(rng)
    nv = rng.uniform(0.01, 0.1, len(y)) if noise_var else None
    noise = Parameter(0.05, transform="softplus") if name.endswith("softplus") else 0.03
    gp = ExactGP(KERNELS[name](), noise, replication=replication)
    gp.set_data(X, y, noise_var=nv)
    params = gp.parameters()
    value = gp.objective()
    grads = torch.autograd.grad(value, [p.raw for p in params])
    expected = np.concatenate([g.numpy().reshape(-1) for g in grads])
    fast = gp.value_and_grad()
    assert fast is not None
    assert fast[0] == pytest.approx(float(value.detach()), rel=1e-12, abs=1e-10)
    np.testing.assert_allclose(fast[1], expected, rtol=1e-9, atol=1e-10 * np.abs(expected).max())


def test_value_and_grad_adds_the_log_prior() -> None:
    rng = np.random.default_rng(2)
    X, y = _data(rng)
    prior = prior_from_spec({"type": "lognormal", "loc": -1.0, "scale": 0.5})
    gp = ExactGP(Matern(2.5, 0.3, 1.0, priors={"lengthscale": prior}), 0.02)
    gp.set_data(X, y)
    value = gp.objective()
    grads = torch.autograd.grad(value, [p.raw for p in gp.parameters()])
    fast = gp.value_and_grad()
    assert fast is not None
    assert fast[0] == pytest.approx(float(value.detach()), rel=1e-12)
    np.testing.assert_allclose(fast[1], np.concatenate([g.numpy().reshape(-1) for g in grads]), rtol=1e-9)


@pytest.mark.parametrize("kernel", [lambda: RationalQuadratic(0.3), lambda: Sum([SE(0.3), Matern(2.5, 0.2)])])
def test_unsupported_kernels_use_autograd(kernel) -> None:
    rng = np.random.default_rng(3)
    X, y = _data(rng)
    gp = ExactGP(kernel(), 0.02)
    gp.set_data(X, y)
    assert gp.value_and_grad() is None


def test_a_subclass_with_its_own_likelihood_uses_autograd() -> None:
    class Tempered(ExactGP):
        def log_marginal_likelihood(self) -> torch.Tensor:
            return 0.5 * super().log_marginal_likelihood()

    rng = np.random.default_rng(4)
    X, y = _data(rng)
    gp = Tempered(SE(0.3), 0.02)
    gp.set_data(X, y)
    assert gp.value_and_grad() is None


def test_a_matrix_that_needs_jitter_falls_back() -> None:
    X = np.array([[0.0], [0.0], [1.0]])
    gp = ExactGP(SE(1.0), Parameter(1e-300, bounds=(0.0, 1.0)), replication="off")
    gp.set_data(X, np.array([1.0, 1.0, 0.0]))
    assert gp.value_and_grad() is None  # the plain factorisation fails: torch's jittered path decides


def test_maximize_with_value_and_grad_reaches_the_same_optimum(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    X, y = _data(rng)
    fits = []
    for fast in (False, True):
        gp = ExactGP(Matern(2.5, 0.1, 1.0), 0.01)
        gp.set_data(X, y)
        res = maximize(gp.objective, gp.parameters(), restarts=2, seed=0,
                       value_and_grad=gp.value_and_grad if fast else None)
        fits.append((res.lml, np.concatenate([p.get_raw() for p in gp.parameters()])))
    assert fits[1][0] == pytest.approx(fits[0][0], abs=1e-7)
    np.testing.assert_allclose(fits[1][1], fits[0][1], atol=1e-4)


def test_the_gp_policy_optimises_without_autograd(monkeypatch: pytest.MonkeyPatch) -> None:
    import lfdkit

    calls = {"objective": 0}
    original = ExactGP.objective

    def counted(self: ExactGP) -> torch.Tensor:
        calls["objective"] += 1
        return original(self)

    monkeypatch.setattr(ExactGP, "objective", counted)
    rng = np.random.default_rng(6)
    X = np.tile(np.linspace(0, 1, 40), 3)[:, None]
    Y = np.column_stack([np.sin(6 * X[:, 0]), np.cos(4 * X[:, 0])]) + 0.05 * rng.standard_normal((120, 2))
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "matern", "nu": 2.5, "lengthscale": 0.1}})
    policy.fit(X, Y)
    assert calls["objective"] == 0  # every evaluation in closed form
    assert policy.fit_info["outputs"][0]["nfev"] > 10


def test_a_kernel_replaced_after_set_data_is_seen() -> None:
    rng = np.random.default_rng(7)
    X, y = _data(rng)
    gp = ExactGP(SE(0.3), 0.02)
    gp.set_data(X, y)
    assert gp.value_and_grad() is not None
    gp.kernel = RationalQuadratic(0.3)  # no closed form: autograd from now on
    assert gp.value_and_grad() is None
    gp.kernel = Matern(2.5, 0.2, active_dims=[1])
    value = gp.objective()
    fast = gp.value_and_grad()
    assert fast is not None and fast[0] == pytest.approx(float(value.detach()), rel=1e-12)
