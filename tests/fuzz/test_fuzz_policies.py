"""Fuzzing saved policy folders (issue 12): whatever ``policy.json`` and ``arrays.npz`` hold,
``lfdkit.load_policy`` either gives a policy whose predictions are finite (variances >= 0), or
raises an lfdkit error of one line. Never another exception, a traceback-worthy crash or a huge
allocation.

Bounded: few examples per test (``derandomize`` for the same examples in every run), a deadline
per example and the process' address space capped while a folder loads. Set
``LFDKIT_FUZZ_EXAMPLES=N`` for a longer randomised search.
"""

from __future__ import annotations

import io
import json
import os
import resource
import shutil
import tempfile
import warnings
import zipfile
from contextlib import contextmanager
from datetime import timedelta
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import numpy.lib.format as npy_format
import pytest
from hypothesis import HealthCheck, given, settings  # the `test` extra of pyproject.toml
from hypothesis import strategies as st

import lfdkit
from lfdkit.errors import LfdkitError

pytestmark = pytest.mark.slow  # hypothesis fuzzing: deselect with -m 'not slow'

#: ``LFDKIT_FUZZ_EXAMPLES=500`` for a longer, randomised search (the default run is short and
#: gives the same examples every time).
_EXAMPLES = int(os.environ.get("LFDKIT_FUZZ_EXAMPLES", "0") or 0)
SETTINGS = settings(max_examples=_EXAMPLES or 25, deadline=timedelta(seconds=10), derandomize=not _EXAMPLES,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

X = np.repeat(np.linspace(0.0, 1.0, 6), 2)[:, None]
Y = np.column_stack([np.sin(3 * X[:, 0]), np.cos(2 * X[:, 0])])
XQ = np.linspace(-0.5, 1.5, 7)[:, None]
SE = {"type": "se", "lengthscale": 0.3}
KINDS = {
    "gp": {"type": "gp", "kernel": SE, "optimize": False},
    "lmc": {"type": "lmc", "kernels": [SE], "rank": 1, "optimize": False},
    "heteroscedastic": {"type": "gp", "kernel": SE, "restarts": 0, "maxiter": 3,
                        "uncertainty": {"type": "heteroscedastic", "max_iter": 1}},
}


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> dict[str, Path]:
    """One fitted, saved policy folder per kind."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for kind, spec in KINDS.items():
            out[kind] = tmp_path_factory.mktemp("fuzz") / kind
            lfdkit.build("policy", spec).fit(X, Y).save(out[kind])
    return out


@contextmanager
def bounded_memory(extra: int = 2 << 30) -> Iterator[None]:
    """Address space capped at ``extra`` bytes above what the process maps now."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    status = Path("/proc/self/status").read_text()
    mapped = next(int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmSize:"))
    cap = mapped + extra if hard == resource.RLIM_INFINITY else min(mapped + extra, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def check_folder(folder: Path) -> str:
    """The property: a policy with finite predictions, or one lfdkit error line. Returns which."""
    try:
        with warnings.catch_warnings(), bounded_memory():
            warnings.simplefilter("ignore")
            policy = lfdkit.load_policy(folder)
            pred = policy.predict(XQ)
    except LfdkitError as exc:
        msg = str(exc)
        assert msg.strip(), f"an empty {type(exc).__name__}"
        assert "\n" not in msg.strip(), f"a {type(exc).__name__} of several lines: {msg!r}"
        return "refused"
    assert np.isfinite(pred.mean).all(), "a loaded policy predicts a non-finite mean"
    assert np.isfinite(pred.var).all() and (pred.var >= 0).all(), "a loaded policy predicts a bad variance"
    return "loaded"


# ------------------------------------------------------------------ strategies
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324, 1e154, -1.0]))


@st.composite
def arrays(draw: Any) -> np.ndarray:
    """A small array of a random dtype and shape (numbers mostly, some strings and booleans)."""
    shape = tuple(draw(st.lists(st.integers(0, 4), max_size=3)))
    kind = draw(st.sampled_from(["f8", "f8", "f8", "i8", "f4", "b1", "U3"]))
    n = int(np.prod(shape)) if shape else 1
    if kind == "U3":
        values = draw(st.lists(st.text(max_size=3), min_size=n, max_size=n))
    elif kind == "b1":
        values = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    elif kind == "i8":
        values = draw(st.lists(st.integers(-2**62, 2**62), min_size=n, max_size=n))
    else:
        values = draw(st.lists(FLOATS, min_size=n, max_size=n))
    with np.errstate(all="ignore"):
        return np.array(values, dtype=kind).reshape(shape)


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _forged_npy(shape: tuple[int, ...], data: bytes) -> bytes:
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    buf.write(data)
    return buf.getvalue()


def write_members(path: Path, members: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)


ARRAY_EDITS = st.sampled_from(["replace", "replace", "scale", "drop", "add", "forge", "truncate", "flip"])


@st.composite
def array_edits(draw: Any) -> tuple[str, Any]:
    edit = draw(ARRAY_EDITS)
    if edit in ("replace", "add"):
        return edit, draw(arrays())
    if edit == "scale":
        return edit, draw(st.sampled_from([-1.0, 0.0, 1e-300, 1e300, np.nan, np.inf, 1e-16, 1e16]))
    if edit == "forge":
        dims = draw(st.lists(st.sampled_from([0, 1, 3, 2**20, 2**31, 2**40, 2**62]), min_size=1, max_size=3))
        return edit, (tuple(dims), draw(st.binary(max_size=64)))
    if edit in ("truncate", "flip"):
        return edit, draw(st.floats(0.0, 1.0))
    return edit, None


def apply_array_edit(folder: Path, key_index: int, edit: str, arg: Any) -> None:
    path = folder / "arrays.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays_ = {k: z[k] for k in z.files}
    keys = sorted(arrays_)
    key = keys[key_index % len(keys)]
    members = {f"{k}.npy": _npy(v) for k, v in arrays_.items()}
    if edit == "replace":
        members[f"{key}.npy"] = _npy(arg)
    elif edit == "scale":
        with np.errstate(all="ignore"):
            members[f"{key}.npy"] = _npy(np.asarray(arrays_[key], dtype=np.float64) * arg)
    elif edit == "drop":
        del members[f"{key}.npy"]
    elif edit == "add":
        members["extra.npy"] = _npy(arg)
    elif edit == "forge":
        members[f"{key}.npy"] = _forged_npy(*arg)
    write_members(path, members)
    if edit in ("truncate", "flip"):
        data = bytearray(path.read_bytes())
        i = min(int(arg * len(data)), len(data) - 1)
        if edit == "truncate":
            path.write_bytes(bytes(data[:i]))
        else:
            data[i] ^= 0xFF
            path.write_bytes(bytes(data))


JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | FLOATS.filter(np.isfinite)
                    | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
                    max_leaves=8)


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / indices) into a JSON value, the root included."""
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, prefix + (i,))
    return out


def apply_json_edit(folder: Path, where: int, value: Any, delete: bool) -> None:
    path = folder / "policy.json"
    meta = json.loads(path.read_text())
    paths = _paths(meta)[1:]
    target = paths[where % len(paths)]
    parent = meta
    for k in target[:-1]:
        parent = parent[k]
    if delete and isinstance(parent, dict):
        del parent[target[-1]]
    else:
        parent[target[-1]] = value
    path.write_text(json.dumps(meta))


@contextmanager
def copied(folder: Path) -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / folder.name
        shutil.copytree(folder, d)
        yield d


# ------------------------------------------------------------------ tests
def test_the_unedited_folders_load(saved):
    for folder in saved.values():
        assert check_folder(folder) == "loaded"


@pytest.mark.parametrize("kind", list(KINDS))
@SETTINGS
@given(key_index=st.integers(0, 200), edit=array_edits())
def test_edited_arrays(saved, kind, key_index, edit):
    with copied(saved[kind]) as d:
        apply_array_edit(d, key_index, *edit)
        check_folder(d)


@pytest.mark.parametrize("kind", list(KINDS))
@SETTINGS
@given(where=st.integers(0, 500), value=JSON, delete=st.booleans())
def test_edited_policy_json(saved, kind, where, value, delete):
    with copied(saved[kind]) as d:
        apply_json_edit(d, where, value, delete)
        check_folder(d)


@SETTINGS
@given(data=st.binary(max_size=300), which=st.sampled_from(["policy.json", "arrays.npz", "inputs.json"]))
def test_garbage_files(saved, data, which):
    with copied(saved["gp"]) as d:
        (d / which).write_bytes(data)
        check_folder(d)
