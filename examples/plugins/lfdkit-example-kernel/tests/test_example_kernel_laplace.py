"""The laplace kernel passes lfdkit's kernel contract, from its spec and as registered."""

import pytest

from lfdkit.testing import check_kernel, check_registered_kernel
from lfdkit_example_kernel.plugin import LaplaceSpec


@pytest.mark.parametrize("spec", [LaplaceSpec(), LaplaceSpec(lengthscale=[0.5, 2.0], variance=3.0),
                                  LaplaceSpec(active_dims=[1], fixed=["variance"])])
def test_laplace_contract(spec):
    check_kernel(spec)


def test_laplace_registered():
    check_registered_kernel("laplace", {"type": "laplace", "lengthscale": 0.3})


def test_to_spec_names_the_type():
    assert LaplaceSpec(lengthscale=0.5).build().to_spec()["type"] == "laplace"
