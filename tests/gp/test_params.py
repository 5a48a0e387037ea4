import numpy as np
import pytest
import torch

from lfdkit.gp.params import Parameter


@pytest.mark.parametrize("transform", ["exp", "softplus"])
def test_value_roundtrip_and_bounds(transform):
    p = Parameter([0.5, 2.0, 300.0], transform=transform, bounds=(1e-3, 1e3))
    np.testing.assert_allclose(p.numpy(), [0.5, 2.0, 300.0], rtol=1e-14)
    assert p.raw.dtype == torch.float64 and p.raw.requires_grad
    lo, hi = p.raw_bounds()[0]
    p.set_raw(np.array([lo, hi, lo]))
    np.testing.assert_allclose(p.numpy(), [1e-3, 1e3, 1e-3], rtol=1e-12)
    p.set_value(4.0)
    np.testing.assert_allclose(p.numpy(), 4.0, rtol=1e-14)


def test_fixed_and_prior():
    p = Parameter(1.0, fixed=True)
    assert not p.raw.requires_grad
    q = Parameter(2.0, prior=torch.distributions.LogNormal(0.0, 1.0))
    expected = torch.distributions.LogNormal(0.0, 1.0).log_prob(torch.tensor(2.0, dtype=torch.float64))
    assert float(q.log_prior().detach()) == pytest.approx(float(expected))
    assert float(Parameter(2.0).log_prior()) == 0.0


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), [1.0, -2.0]])
def test_rejects_non_positive(bad):
    with pytest.raises(ValueError):
        Parameter(bad)
