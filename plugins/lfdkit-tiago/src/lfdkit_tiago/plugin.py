"""lfdkit plugin module of lfdkit-tiago (entry point ``lfdkit: tiago``)."""

from __future__ import annotations

from lfdkit import hookimpl


@hookimpl
def lfdkit_register_backends() -> list[type]:
    """The ``pybullet_tiago`` robot backend."""
    from lfdkit_tiago.spec import TiagoBackendSpec

    return [TiagoBackendSpec]
