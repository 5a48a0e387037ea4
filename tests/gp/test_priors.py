import numpy as np
import pytest
import torch

import lfdkit
from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels import SE
from lfdkit.gp.optimize import maximize
from lfdkit.gp.priors import GammaPrior, HalfNormalPrior, LogNormalPrior, prior_from_spec

v = torch.tensor([0.3, 1.0, 4.0], dtype=torch.float64)


@pytest.mark.parametrize(
    "ours,ref",
    [
        (LogNormalPrior(-0.5, 0.7), torch.distributions.LogNormal(-0.5, 0.7)),
        (GammaPrior(2.5, 1.5), torch.distributions.Gamma(torch.tensor(2.5, dtype=torch.float64), torch.tensor(1.5, dtype=torch.float64))),
        (HalfNormalPrior(2.0), torch.distributions.HalfNormal(2.0)),
    ],
)
def test_log_densities_and_spec(ours, ref):
    torch.testing.assert_close(ours.log_prob(v), ref.log_prob(v).to(torch.float64), rtol=1e-6, atol=1e-6)
    assert prior_from_spec(ours.to_spec()).to_spec() == ours.to_spec()


def test_prior_pulls_the_map_estimate_and_round_trips():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 5, (25, 1))
    y = np.sin(2 * X[:, 0]) + 0.1 * rng.normal(size=25)
    found = []
    for priors in ({}, {"lengthscale": {"type": "lognormal", "loc": float(np.log(3.0)), "scale": 0.05}}):
        k = lfdkit.build("kernel", {"type": "se", "priors": priors})
        gp = ExactGP(k, 0.05)
        gp.set_data(X, y)
        maximize(gp.objective, gp.parameters())
        found.append(float(k.lengthscale.numpy()))
        assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()
    assert found[0] < 1.5 and abs(found[1] - 3.0) < 0.5
    with pytest.raises(lfdkit.errors.SpecError):
        lfdkit.build("kernel", {"type": "se", "priors": {"period": {"type": "gamma"}}})
