"""Kernel library (torch float64). See :mod:`lfdkit.gp.kernels.base` for how to write one."""

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.kernels.basic import Constant, White
from lfdkit.gp.kernels.combination import Product, Sum
from lfdkit.gp.kernels.linear import Linear
from lfdkit.gp.kernels.periodic import Periodic
from lfdkit.gp.kernels.stationary import SE, Matern, RationalQuadratic, Stationary

__all__ = [
    "Constant", "Kernel", "Linear", "Matern", "Periodic", "Product", "RationalQuadratic", "SE",
    "Stationary", "Sum", "White",
]
