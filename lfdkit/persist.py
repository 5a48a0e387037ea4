"""Saving and loading policies: ``DIR/policy.json`` + ``DIR/arrays.npz``, never pickle.

``policy.json`` holds ``format``, ``lfdkit_version``, ``policy`` (the task-file mapping of the
policy, with learnt hyperparameters, which ``lfdkit.build("policy", .)`` accepts), and
whatever else the policy class writes (shapes, per-output kernels, fit_info). ``arrays.npz``
holds the arrays (training data etc.), read with ``allow_pickle=False``.

A policy class supports this by implementing ``save(dir)`` (calling :func:`write_policy`)
and ``load_state(meta, arrays, build_kernel)``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.errors import DataError

FORMAT = "lfdkit.policy/1"
META_FILE = "policy.json"
ARRAYS_FILE = "arrays.npz"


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


def load_policy(directory: str | Path) -> Any:
    """Build the saved policy through ``lfdkit.build("policy", spec)`` and restore its state."""
    import lfdkit

    meta, arrays = read_policy_files(directory)
    policy = lfdkit.build("policy", meta["policy"])
    policy.load_state(meta, arrays, lambda spec: lfdkit.build("kernel", spec))
    return policy
