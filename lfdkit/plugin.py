"""The public API for plugin authors: everything a plugin package imports comes from here.

``lfdkit.plugin`` and :mod:`lfdkit.testing` are the stable surface of plugin contract 1.0. The
internal modules they re-export from (``lfdkit.spec.*``, ``lfdkit.gp.*``, ``lfdkit.contracts``,
...) may move between releases; import from here, never from them. Names resolve lazily, so
that ``from lfdkit.plugin import hookimpl, ComponentSpec`` does not import torch.

What is here (``docs/plugins.md`` walks through each kind):

- registration: ``hookimpl`` (implement the hooks of :mod:`lfdkit.hookspecs`), ``Command``;
- spec side: ``ComponentSpec`` and the spec base of each kind (``KernelSpec`` with the common
  kernel keys, ``KernelSpecBase`` without them, ``PolicySpec``, ``InterfaceSpec``,
  ``AlignerSpec``, ``AdaptationSpec``, ``UncertaintySpec``, ``BackendSpec``), ``Component(kind)``
  for a field holding another component, and the field types (``PositiveFloat``, ...);
- the errors to raise (``DataError``, ``SpecError``, ``NumericalError``, ...);
- runtime side: the ``Kernel`` base class (with ``Parameter``), the ``typing.Protocol`` of every
  other kind (``Policy``, ``Prediction``, ``Interface``, ``Aligner``, ``FittingAligner``,
  ``Alignment``, ``DescribedAlignment``, ``CausalAlignment``, ``Adaptation``, ``Uncertainty``,
  ``Backend``, ``Protocol``, ``Metric``, ``PredictiveDistribution``; from :mod:`lfdkit.contracts`,
  where each states inputs, outputs, postconditions and errors), the built-in prediction
  dataclass ``GaussianPrediction``, ``Demonstration`` / ``Dataset`` and the demonstration file
  readers and writers, ``write_policy`` / ``write_adapted`` / ``load_policy`` for saving
  policies, and ``score`` (a registered metric of a prediction, for protocols).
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
    "KernelSpec": "lfdkit.spec.kernel:KernelSpec",
    "KernelSpecBase": "lfdkit.spec.kernel:KernelSpecBase",
    "PolicySpec": "lfdkit.spec.kinds:PolicySpec",
    "InterfaceSpec": "lfdkit.spec.kinds:InterfaceSpec",
    "AlignerSpec": "lfdkit.spec.kinds:AlignerSpec",
    "AdaptationSpec": "lfdkit.spec.kinds:AdaptationSpec",
    "UncertaintySpec": "lfdkit.spec.kinds:UncertaintySpec",
    "BackendSpec": "lfdkit.spec.kinds:BackendSpec",
    # field types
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
    "NotPositiveDefiniteError": "lfdkit.errors:NotPositiveDefiniteError",
    # runtime side: kernels
    "Kernel": "lfdkit.gp.kernels.base:Kernel",
    "Parameter": "lfdkit.gp.params:Parameter",
    # runtime side: the protocol of every other kind
    "Policy": "lfdkit.contracts:Policy",
    "Prediction": "lfdkit.contracts:Prediction",
    "Interface": "lfdkit.contracts:Interface",
    "Aligner": "lfdkit.contracts:Aligner",
    "Alignment": "lfdkit.contracts:Alignment",
    "FittingAligner": "lfdkit.contracts:FittingAligner",
    "DescribedAlignment": "lfdkit.contracts:DescribedAlignment",
    "CausalAlignment": "lfdkit.contracts:CausalAlignment",
    "Adaptation": "lfdkit.contracts:Adaptation",
    "Uncertainty": "lfdkit.contracts:Uncertainty",
    "Backend": "lfdkit.contracts:Backend",
    "ExecutionContext": "lfdkit.context:ExecutionContext",  # what Backend.execute gets
    "RunOutputs": "lfdkit.context:RunOutputs",  # the one output API (registered before written)
    "Protocol": "lfdkit.contracts:EvaluationProtocol",
    "Metric": "lfdkit.contracts:Metric",
    "PredictiveDistribution": "lfdkit.contracts:PredictiveDistribution",
    # runtime side: data and persistence
    "GaussianPrediction": "lfdkit.policies.gp:Prediction",
    # evaluation: score a prediction with a registered metric (inside a protocol's run)
    "score": "lfdkit.evaluation:score",
    "write_policy": "lfdkit.persist:write_policy",
    "write_adapted": "lfdkit.persist:write_adapted",
    "load_policy": "lfdkit.persist:load_policy",
    "Demonstration": "lfdkit.data.demonstration:Demonstration",
    "Dataset": "lfdkit.data.demonstration:Dataset",
    "read_demonstration": "lfdkit.data.formats:read",
    "write_demonstration": "lfdkit.data.formats:write",
    "read_npz": "lfdkit.data.formats:read_npz",
    "write_npz": "lfdkit.data.formats:write_npz",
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
