"""Contract tests for every component kind, for built-ins and third-party plugins alike.

``lfdkit.testing`` and :mod:`lfdkit.plugin` are the stable surface of plugin contract 1.0. Each
function takes the component's spec (a spec object, a spec class, or the task-file mapping of
a registered type) and raises ``AssertionError`` naming the broken rule; call it from the
plugin package's own tests:

==========================  =====================================================  ==========================
kind                        function                                               protocol
==========================  =====================================================  ==========================
kernel                      :func:`check_kernel`, :func:`check_registered_kernel`  ``lfdkit.plugin.Kernel``
policy                      :func:`check_policy`                                   ``lfdkit.plugin.Policy``
uncertainty                 :func:`check_uncertainty`                              ``lfdkit.plugin.Uncertainty``
interface                   :func:`check_interface`                                ``lfdkit.plugin.Interface``
aligner                     :func:`check_aligner`                                  ``lfdkit.plugin.Aligner``
adaptation                  :func:`check_adaptation`                               ``lfdkit.plugin.Adaptation``
backend                     :func:`check_backend`                                  ``lfdkit.plugin.Backend``
metric                      :func:`check_metric` (the metric object)               ``lfdkit.plugin.Metric``
protocol                    :func:`check_protocol` (its registered name)           ``lfdkit.plugin.Protocol``
==========================  =====================================================  ==========================

Helpers: :class:`PointMassPolicy` (a minimal fitted policy for backends),
:func:`example_demonstrations`, :func:`example_design`, :func:`example_policy`.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "check_kernel": "lfdkit.testing.kernels",
    "check_registered_kernel": "lfdkit.testing.kernels",
    "check_policy": "lfdkit.testing.policies",
    "check_uncertainty": "lfdkit.testing.policies",
    "check_interface": "lfdkit.testing.interfaces",
    "check_aligner": "lfdkit.testing.aligners",
    "check_adaptation": "lfdkit.testing.adaptations",
    "example_policy": "lfdkit.testing.adaptations",
    "check_backend": "lfdkit.testing.backends",
    "check_metric": "lfdkit.testing.evaluation",
    "check_protocol": "lfdkit.testing.evaluation",
    "PointMassPolicy": "lfdkit.testing._common",
    "example_demonstrations": "lfdkit.testing._common",
    "example_design": "lfdkit.testing._common",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'lfdkit.testing' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
