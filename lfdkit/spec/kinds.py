"""Spec bases per component kind (core plumbing; plugins import them from :mod:`lfdkit.plugin`).

Each base fixes ``kind`` so that a subclass only adds ``type: Literal["name"] = "name"``, its
fields and ``build()``; the runtime object ``build()`` returns must satisfy the protocol of its
kind in :mod:`lfdkit.contracts`. Kernels have their own bases with the common kernel keys
(:mod:`lfdkit.spec.kernel`).
"""

from __future__ import annotations

from typing import Any, ClassVar

from lfdkit.spec.base import ComponentSpec


class PolicySpec(ComponentSpec):
    """Base of policy specs (kind ``policy``); ``build()`` returns a :class:`lfdkit.contracts.Policy`."""

    kind: ClassVar[str] = "policy"


class InterfaceSpec(ComponentSpec):
    """Base of demonstration-source specs (kind ``interface``); ``build()`` returns a
    :class:`lfdkit.contracts.Interface`.

    ``file_fields`` names the fields that hold file paths or glob patterns (relative to the task
    file's folder): :func:`lfdkit.testing.check_interface` points them at a missing file and
    expects a :class:`~lfdkit.errors.DataError`. Leave it empty for sources that read no files.
    """

    kind: ClassVar[str] = "interface"
    #: fields holding paths (``str`` or ``list[str]``), relative to the task file's folder
    file_fields: ClassVar[tuple[str, ...]] = ()


class AlignerSpec(ComponentSpec):
    """Base of aligner specs (kind ``aligner``); ``build()`` returns a :class:`lfdkit.contracts.Aligner`."""

    kind: ClassVar[str] = "aligner"


class AdaptationSpec(ComponentSpec):
    """Base of adaptation specs (kind ``adaptation``); ``build()`` returns a
    :class:`lfdkit.contracts.Adaptation`.

    ``restore(saved, arrays, parts)`` (classmethod) rebuilds the adapted policy this adaptation
    made from what its ``save`` wrote with :func:`lfdkit.persist.write_adapted` (``adapted:
    {type: <this spec's type>, ...}``): ``saved`` the ``adapted`` mapping of ``policy.json``,
    ``arrays`` its ``arrays.npz`` entries (name -> array), ``parts`` the wrapped policies loaded
    from their sub-folders, in order. ``lfdkit.load_policy`` finds the spec in the registry by
    that ``type``, so a plugin's adapted policy saves and reloads. Postcondition: the restored
    policy predicts bit for bit what the saved one did. Bad saved data is a
    :class:`~lfdkit.errors.DataError` (or ``KeyError``/``ValueError``, named with the file).
    Default: the adaptation's policies cannot be reloaded (a ``DataError``).
    """

    kind: ClassVar[str] = "adaptation"

    @classmethod
    def restore(cls, saved: Any, arrays: Any, parts: list[Any]) -> Any:
        from lfdkit.errors import DataError

        raise DataError(f"adaptation {cls.type_name()!r} cannot reload the policies it makes "
                        "(its spec has no restore())")


class UncertaintySpec(ComponentSpec):
    """Base of task-uncertainty specs (kind ``uncertainty``); ``build()`` returns a
    :class:`lfdkit.contracts.Uncertainty`."""

    kind: ClassVar[str] = "uncertainty"


class BackendSpec(ComponentSpec):
    """Base of robot-backend specs (kind ``backend``); ``build()`` returns a
    :class:`lfdkit.contracts.Backend`."""

    kind: ClassVar[str] = "backend"
