"""The public API for plugin authors: everything a plugin package imports comes from here.

``lfdkit.plugin`` and :mod:`lfdkit.testing` are the stable surface (plugin contract 1.0);
the modules they re-export from may move between releases. Names resolve lazily, so that
``from lfdkit.plugin import hookimpl, ComponentSpec`` does not import torch.
"""

from __future__ import annotations

import importlib
from typing import Any

from lfdkit import hookimpl

#: public name -> "module:attribute" it currently lives in
_EXPORTS: dict[str, str] = {
    # registration
    "Command": "lfdkit.command:Command",
    # spec side
    "ComponentSpec": "lfdkit.spec.base:ComponentSpec",
    "Component": "lfdkit.spec.base:Component",
    "KernelSpec": "lfdkit.builtins.kernels:KernelSpec",
    "FiniteFloat": "lfdkit.spec.types:FiniteFloat",
    "PositiveFloat": "lfdkit.spec.types:PositiveFloat",
    "NonNegativeFloat": "lfdkit.spec.types:NonNegativeFloat",
    "UnitFloat": "lfdkit.spec.types:UnitFloat",
    "OpenUnitFloat": "lfdkit.spec.types:OpenUnitFloat",
    "PositiveInt": "lfdkit.spec.types:PositiveInt",
    "NonNegativeInt": "lfdkit.spec.types:NonNegativeInt",
    # errors
    "LfdkitError": "lfdkit.errors:LfdkitError",
    "SpecError": "lfdkit.errors:SpecError",
    "DataError": "lfdkit.errors:DataError",
    "PluginError": "lfdkit.errors:PluginError",
    "NumericalError": "lfdkit.errors:NumericalError",
    # runtime side
    "Kernel": "lfdkit.gp.kernels.base:Kernel",
    "Demonstration": "lfdkit.data.demonstration:Demonstration",
    "Dataset": "lfdkit.data.demonstration:Dataset",
}

__all__ = ["hookimpl", *_EXPORTS]


def __getattr__(name: str) -> Any:
    try:
        target = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'lfdkit.plugin' has no attribute {name!r}") from None
    module, attr = target.split(":")
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
