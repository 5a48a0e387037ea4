"""Saving and loading policies: ``DIR/policy.json`` + ``DIR/arrays.npz``, never pickle.

``policy.json`` holds ``format``, ``lfdkit_version``, ``policy`` (the task-file mapping of the
policy, with learnt hyperparameters, which ``lfdkit.build("policy", .)`` accepts), and
whatever else the policy class writes (shapes, per-output kernels, fit_info). ``arrays.npz``
holds the arrays (training data etc.), read with ``allow_pickle=False``.

A policy class supports this by implementing ``save(dir)`` (calling :func:`write_policy`)
and ``load_state(meta, arrays, build_kernel)``.

A policy with typed inputs (an ``input_schema``, :class:`lfdkit.inputs.InputSchema`) also
gets ``DIR/inputs.json``: :func:`write_input_schema` is the one writer, called by every
``save`` decorated with :func:`saves_input_schema` (all subclasses of
:class:`lfdkit.policies.base.GPPolicyBase`) and by :func:`save_policy`; :func:`load_policy`
reads it back into ``policy.input_schema``.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from lfdkit.errors import DataError
from lfdkit.inputs import InputSchema

FORMAT = "lfdkit.policy/1"
META_FILE = "policy.json"
ARRAYS_FILE = "arrays.npz"
INPUTS_FILE = "inputs.json"

_Save = TypeVar("_Save", bound=Callable[..., Any])


def write_policy(directory: str | Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``meta`` (JSON-compatible; must hold ``policy``) and ``arrays`` into ``directory``."""
    from lfdkit import __version__

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    full = {"format": FORMAT, "lfdkit_version": __version__, **meta}
    (d / META_FILE).write_text(json.dumps(full, indent=2, allow_nan=False) + "\n")
    np.savez(d / ARRAYS_FILE, **{k: np.asarray(v) for k, v in arrays.items()})
    return d


def read_policy_files(directory: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read ``policy.json`` and ``arrays.npz``; a missing or malformed file is a :class:`DataError`."""
    d = Path(directory)
    try:
        meta = json.loads((d / META_FILE).read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"{d / META_FILE}: cannot read the saved policy: {exc}") from None
    if meta.get("format") != FORMAT or "policy" not in meta:
        raise DataError(f"{d / META_FILE}: not an lfdkit policy (format {meta.get('format')!r})")
    try:
        with np.load(d / ARRAYS_FILE, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise DataError(f"{d / ARRAYS_FILE}: cannot read the saved arrays: {exc}") from None
    return meta, arrays


def write_input_schema(directory: str | Path, schema: InputSchema | None) -> None:
    """Write ``schema`` to ``directory/inputs.json``; with ``None`` remove a stale one, so that a
    policy saved over another never inherits its inputs."""
    path = Path(directory) / INPUTS_FILE
    if schema is None:
        path.unlink(missing_ok=True)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(schema.to_json(), indent=2) + "\n", encoding="utf-8")


def read_input_schema(directory: str | Path) -> InputSchema | None:
    """The schema in ``directory/inputs.json`` (None without the file); malformed: :class:`DataError`."""
    path = Path(directory) / INPUTS_FILE
    if not path.exists():
        return None
    try:
        return InputSchema.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise DataError(f"{path}: cannot read the saved input schema: {exc}") from None


def saves_input_schema(save: _Save) -> _Save:
    """Decorate a policy's ``save(directory, ...)`` so that it also writes the policy's
    ``input_schema`` (:func:`write_input_schema`)."""
    if getattr(save, "_saves_input_schema", False):
        return save

    @functools.wraps(save)
    def wrapper(self: Any, directory: str | Path, *args: Any, **kwargs: Any) -> Any:
        out = save(self, directory, *args, **kwargs)
        write_input_schema(directory, getattr(self, "input_schema", None))
        return out

    wrapper._saves_input_schema = True  # type: ignore[attr-defined]
    return wrapper  # type: ignore[return-value]


def save_policy(policy: Any, directory: str | Path) -> Path:
    """``policy.save(directory)`` plus its input schema, for any policy (also one whose ``save``
    is not decorated with :func:`saves_input_schema`, e.g. from a plugin)."""
    policy.save(directory)
    write_input_schema(directory, getattr(policy, "input_schema", None))
    return Path(directory)


def load_policy(directory: str | Path) -> Any:
    """Build the saved policy through ``lfdkit.build("policy", spec)`` and restore its state,
    with its ``input_schema`` when ``inputs.json`` is there (checked against the input width)."""
    import lfdkit

    meta, arrays = read_policy_files(directory)
    policy = lfdkit.build("policy", meta["policy"])
    policy.load_state(meta, arrays, lambda spec: lfdkit.build("kernel", spec))
    schema = read_input_schema(directory)
    if schema is not None:
        width = getattr(policy, "input_dim", None)
        if width and schema.width != width:
            raise DataError(f"{Path(directory) / INPUTS_FILE}: the inputs {schema.names} take {schema.width} "
                            f"columns but the policy was fitted on {width}")
        policy.input_schema = schema
    return policy
