"""Every registered kernel (plugins included) satisfies the kernel contract."""

import pytest

from lfdkit.gp.kernels import SE, Linear, Matern, Periodic, White
from lfdkit.registry import get_registry
from lfdkit.testing.kernels import check_kernel, check_registered_kernel

NAMES = sorted(get_registry().entries["kernel"])


@pytest.mark.parametrize("name", NAMES)
def test_registered_kernel_contract(name):
    check_registered_kernel(name)


@pytest.mark.parametrize(
    "kernel",
    [
        SE([0.5, 2.0], 1.5, fixed=["variance"], bounds={"lengthscale": (0.1, 10.0)}),
        Matern(0.5, 0.3) * Periodic(0.8, 2.0) + Linear(0.5, 0.2) + White(0.1),
        SE(1.0, active_dims=[1]) * Matern(1.5, 2.0, active_dims=[0]),
    ],
    ids=["se-ard-fixed-bounds", "composite", "active-dims"],
)
def test_kernel_instances_contract(kernel):
    check_kernel(kernel)


def test_contract_catches_a_broken_kernel():
    class Broken(SE):
        type_name = "se"

        def forward_diag(self, X):
            return 2 * super().forward_diag(X)

    with pytest.raises(AssertionError, match="diag"):
        check_kernel(Broken(1.0), spec_roundtrip=False)
