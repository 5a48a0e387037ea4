"""Kernel library (torch float64). See :mod:`lfdkit.gp.kernels.base` for how to write one."""

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.kernels.combination import Product, Sum
from lfdkit.gp.kernels.stationary import SE, Matern, RationalQuadratic, Stationary

__all__ = ["Kernel", "Matern", "Product", "RationalQuadratic", "SE", "Stationary", "Sum"]
