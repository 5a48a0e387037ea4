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


@pytest.mark.parametrize("value, shown", [(0.05, "0.05"), ([0.5, 20.0], r"\[20.0\]")])
def test_initial_value_outside_the_bounds_is_rejected(value, shown):
    """The message names the parameter, the offending value(s) and the bounds."""
    with pytest.raises(ValueError, match=rf"'lengthscale': initial value {shown} lies outside its bounds \[0.1, 10\]"):
        Parameter(value, bounds=(0.1, 10.0), name="lengthscale")
    with pytest.raises(ValueError, match="outside its bounds"):
        Parameter(2e5)  # above the default upper bound 1e5


@pytest.mark.parametrize("transform", ["exp", "softplus"])
def test_value_at_a_bound_survives_the_transform_round_trip(transform):
    """A fitted value sitting on a bound is saved as transform(inverse(bound)), a few ulps off."""
    for bound in (1e-5, np.pi, 0.4 * np.sqrt(0.1)):
        p = Parameter(bound, transform=transform, bounds=(1e-5, bound) if bound > 1e-5 else None)
        again = Parameter(p.tolist(), transform=transform, bounds=p.bounds)
        assert again.tolist() == pytest.approx(bound, rel=1e-12)


def test_kernel_names_itself_in_the_bounds_error():
    from lfdkit.gp.kernels import SE

    with pytest.raises(ValueError, match=r"se kernel: hyperparameter 'lengthscale': initial value 1.0 .*\[2, 10\]"):
        SE(1.0, bounds={"lengthscale": (2.0, 10.0)})
