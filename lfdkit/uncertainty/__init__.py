"""Task-uncertainty models of the policy (thesis 6.2.1): numerics only.

* :mod:`lfdkit.uncertainty.correlation` — noise correlations c(x, x'): white (6.44), SE (6.45);
* :mod:`lfdkit.uncertainty.homoscedastic` — :class:`Homoscedastic`, the plain GP noise;
* :mod:`lfdkit.uncertainty.heteroscedastic` — :class:`MostLikelyHeteroscedastic` (Algorithm 4)
  and the policy it makes, :class:`HeteroscedasticGPPolicy`.

An uncertainty model's runtime object has ``make_policy(base) -> policy``: given the (unfitted)
:class:`lfdkit.policies.gp.GPPolicy` built from the policy spec, it returns the policy to fit.
"""

from lfdkit.uncertainty.correlation import SECorrelation, WhiteCorrelation
from lfdkit.uncertainty.heteroscedastic import (
    HeteroscedasticGPPolicy,
    HeteroscedasticPrediction,
    MostLikelyHeteroscedastic,
)
from lfdkit.uncertainty.homoscedastic import Homoscedastic

__all__ = [
    "HeteroscedasticGPPolicy",
    "HeteroscedasticPrediction",
    "Homoscedastic",
    "MostLikelyHeteroscedastic",
    "SECorrelation",
    "WhiteCorrelation",
]
