"""Every registered kernel (plugins included) satisfies the kernel contract."""

import numpy as np
import pytest

import lfdkit
from lfdkit.gp.kernels import SE, Linear, Matern, Periodic, Product, Sum, White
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


# ---------------------------------------------------------------- mixed inputs and offsets
CATEGORY = {"type": "compound_symmetry", "levels": 3, "active_dims": [1]}
POSE = {"type": "se3", "active_dims": [1, 2, 3, 4, 5, 6]}


@pytest.mark.parametrize("composite", ["sum", "product", "anova"])
@pytest.mark.parametrize("child", [CATEGORY, POSE, {"type": "integer", "kernel": {"type": "cosine"}, "active_dims": [1]}],
                         ids=["category", "pose", "integer"])
def test_every_composite_draws_each_childs_inputs(composite, child):
    """sum / product / anova share one example_inputs: a child's columns come from that child."""
    check_registered_kernel(composite, {"type": composite, "kernels": [{"type": "se", "active_dims": [0]}, child]})


def test_composite_with_its_own_active_dims_places_the_childs_columns():
    # the children index the composite's columns [2, 3]: the category code lands in column 3
    mapping = {"type": "sum", "active_dims": [2, 3], "kernels": [{"type": "se", "active_dims": [0]}, CATEGORY]}
    k = lfdkit.build("kernel", mapping)
    X = k.example_inputs(20, np.random.default_rng(0))
    assert X.shape[1] >= 4 and set(X[:, 3]) <= {0.0, 1.0, 2.0}
    check_kernel(k)


def test_composites_share_one_example_inputs():
    from lfdkit.gp.kernels.anova import Anova
    from lfdkit.gp.kernels.base import Composite

    for cls in (Sum, Product, Anova):
        assert issubclass(cls, Composite) and "example_inputs" not in vars(cls)


@pytest.mark.parametrize("mapping", [
    POSE,
    {"type": "se3", "active_dims": [2, 3, 4], "rho": [1.0, 0.0]},
    {"type": "se3_dot", "active_dims": [1, 2, 3, 4, 5, 6]},
    {"type": "compound_symmetry", "levels": 3, "active_dims": [2]},
    {"type": "group_compound_symmetry", "groups": [0, 0, 1], "active_dims": [3]},
    {"type": "integer", "kernel": {"type": "se"}, "active_dims": [2]},
    {"type": "integer", "warp": {"type": "piecewise_linear", "knots": [2, 3, 4]}, "kernel": {"type": "cosine"},
     "active_dims": [1]},
], ids=["se3", "se3-rotation", "se3_dot", "compound_symmetry", "group_compound_symmetry", "integer", "integer-pwl"])
def test_non_real_kernels_at_an_offset(mapping):
    """Poses, integers and categories after other columns (e.g. phase first) pass the contract."""
    k = lfdkit.build("kernel", mapping)
    assert k.input_dim_hint() >= max(mapping["active_dims"]) + 1
    check_kernel(k)
