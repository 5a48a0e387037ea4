"""Policy adaptation (thesis 6.4): via-point constraints and products of policies; numerics only.

Every operator returns a *new* policy object and never refits or modifies the one it is given:

* :class:`~lfdkit.adaptation.via_points.ViaPoints` — ``ViaPoints(...).apply(policy)`` (6.77-6.90);
* :class:`~lfdkit.adaptation.product.PolicyProduct` — ``PolicyProduct().apply(p1, p2, ...)``
  (6.91-6.96);
* :func:`~lfdkit.adaptation.online.online_adaptation_mspe` — the door task's online evaluation.

The Gaussian algebra lives in :mod:`lfdkit.adaptation.gaussian`.
"""

from lfdkit.adaptation.gaussian import condition, gaussian_product
from lfdkit.adaptation.online import online_adaptation_mspe
from lfdkit.adaptation.product import PolicyProduct, ProductPolicy
from lfdkit.adaptation.via_points import ViaPointPolicy, ViaPoints

__all__ = ["PolicyProduct", "ProductPolicy", "ViaPointPolicy", "ViaPoints", "condition",
           "gaussian_product", "online_adaptation_mspe"]
