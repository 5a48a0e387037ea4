"""Backend (robot) contract checks (:class:`lfdkit.contracts.Backend`), reusable by any plugin
package::

    from lfdkit.testing import PointMassPolicy, check_backend

    def test_my_robot(tmp_path):
        check_backend({"type": "my_robot"}, tmp_path, outputs=["x", "y"])

:func:`check_backend` (each failure an ``AssertionError`` saying which) executes a policy (by
default a :class:`~lfdkit.testing._common.PointMassPolicy` moving on a line through the
``outputs``; pass ``policy`` for a robot that needs a particular motion) and checks:

1. ``execute(policy, context)`` returns a non-empty dict of metric name -> finite number;
2. the policy is not modified (it predicts as before);
3. every file written under ``context.out_dir`` is a claimed output (``context.files.file(name)``
   / ``context.files.folder(name)``, or ``context.files.claim(name)`` before writing it), and
   none was claimed after it had been written.

The context is a real :class:`lfdkit.context.ExecutionContext` (``outputs``: the output names,
``inputs``: one real input ``phase``, ``attributes``: ``attributes``, ``files`` on the folder).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from lfdkit.testing._common import PointMassPolicy, as_spec, assert_finite_metrics, spec_label


def _files(base: Path) -> set[str]:
    out = set()
    for root, _dirs, files in os.walk(base):
        for f in files:
            out.add(str((Path(root) / f).relative_to(base)))
    return out


class _CheckedOutputs:
    """Builds a :class:`lfdkit.context.RunOutputs` on a plain folder that also notes names claimed
    after their file had been written (``late``)."""

    @staticmethod
    def make(directory: Path) -> Any:
        from lfdkit.context import RunOutputs

        class Outputs(RunOutputs):
            late: list[str]

            def claim(self, name: str) -> Path:
                if (self.path / name.rstrip("/")).exists() and name not in self.names:
                    self.late.append(name)
                return super().claim(name)

        out = Outputs(directory=directory)
        out.late = []
        return out


def check_backend(spec: Any, directory: str | Path | None = None, policy: Any = None,
                  outputs: Sequence[str] = ("x", "y"), attributes: Mapping[str, Any] | None = None,
                  seed: int = 0) -> dict[str, Any]:
    """Run the backend contract on the backend ``spec`` builds (a spec object, class or mapping),
    writing into ``directory`` (default: a temporary folder); ``outputs`` are the policy's output
    names, ``attributes`` the demonstrations' common attributes the context offers. Returns the
    metrics."""
    from lfdkit.context import ExecutionContext
    from lfdkit.contracts import Backend
    from lfdkit.inputs import InputSchema, Variable

    spec = as_spec("backend", spec)
    where = spec_label(spec)
    backend = spec.build()
    assert isinstance(backend, Backend), f"{where}: build() returned a {type(backend).__name__} without execute()"
    if policy is None:
        policy = PointMassPolicy(start=np.zeros(len(outputs)), goal=np.linspace(0.1, 0.2, len(outputs)),
                                 output_names=list(outputs))
    Xs = np.linspace(0.0, 1.0, 11)[:, None]
    before = policy.predict(Xs)
    mean0, var0 = np.array(before.mean, copy=True), np.array(before.var, copy=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(directory) if directory is not None else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        existing = _files(out)
        files = _CheckedOutputs.make(out)
        ctx = ExecutionContext(inputs=InputSchema([Variable("phase")]), outputs=tuple(outputs), files=files,
                               attributes=MappingProxyType(dict(attributes or {})), seed=seed,
                               rng=np.random.default_rng(seed))
        metrics = backend.execute(policy, ctx)
        assert metrics, f"{where}: execute() returned no metrics"
        assert_finite_metrics(metrics, f"{where}: execute()")
        now = policy.predict(Xs)
        assert np.array_equal(now.mean, mean0) and np.array_equal(now.var, var0), \
            f"{where}: execute() modified the policy"
        written = _files(out) - existing
        claimed = [str(Path(a)) for a in files.names]
        unclaimed = sorted(f for f in written if f not in claimed
                           and not any(f.startswith(c + os.sep) for c in claimed))
        assert not unclaimed, f"{where}: execute() wrote files it did not claim as outputs: {unclaimed[:5]}"
        assert not files.late, f"{where}: execute() claimed outputs after writing them: {files.late[:5]}"
    return dict(metrics)
