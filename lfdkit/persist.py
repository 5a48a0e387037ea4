"""Saving and loading policies: ``DIR/policy.json`` + ``DIR/arrays.npz``, never pickle.

``policy.json`` holds ``format``, ``lfdkit_version``, ``policy`` (the task-file mapping of the
policy, with learnt hyperparameters, which ``lfdkit.build("policy", .)`` accepts), and
whatever else the policy class writes (shapes, per-output kernels, fit_info). ``arrays.npz``
holds the arrays (training data etc.), read with ``allow_pickle=False``.

A policy class supports this by implementing ``save(dir)`` (calling :func:`write_policy`)
and ``load_state(meta, arrays, build_kernel)``.

Loading validates in one place (:func:`read_policy_files`, :func:`check_saved_state`,
:func:`load_policy`): a saved folder that is unreadable, incomplete or inconsistent is a
:class:`DataError` naming the file (``DIR/policy.json`` or ``DIR/arrays.npz``) and what is
wrong, never a stray ``KeyError`` or a policy that predicts garbage. ``meta`` and ``arrays``
reach ``load_state`` as :class:`SavedEntries` (a missing key is such a DataError), and
:func:`saved_raw` checks a raw parameter vector against the parameters it sets. A policy
saved by a newer lfdkit loads with a warning; an unknown ``format`` is refused.

An adapted policy (via-points, products; :mod:`lfdkit.adaptation`) is saved by
:func:`write_adapted`: ``policy.json`` holds ``adapted`` (its ``type`` and settings, dispatched
on by :func:`load_policy` through the registered adaptation's spec, ``AdaptationSpec.restore``) and ``parts``, the sub-folders holding
the wrapped policies in this same format (recursively); ``arrays.npz`` the adaptation's arrays.

A policy with typed inputs (an ``input_schema``, :class:`lfdkit.inputs.InputSchema`) also
gets ``DIR/inputs.json``: :func:`write_input_schema` is the one writer, called by every
``save`` decorated with :func:`saves_input_schema` (all subclasses of
:class:`lfdkit.policies.base.GPPolicyBase`) and by :func:`save_policy`; :func:`load_policy`
reads it back into ``policy.input_schema``.
"""

from __future__ import annotations

import functools
import json
import re
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from lfdkit.data.npzcheck import load_npz
from lfdkit.errors import DataError, LfdkitError
from lfdkit.gp.scaling import STD_MAX, STD_MIN, standardise_outputs
from lfdkit.inputs import InputSchema
from lfdkit.runfolder import replacing_file, write_file
from lfdkit.safeio import read_json

if TYPE_CHECKING:
    from lfdkit.gp.params import Parameter

FORMAT = "lfdkit.policy/1"
META_FILE = "policy.json"
ARRAYS_FILE = "arrays.npz"
INPUTS_FILE = "inputs.json"

_Save = TypeVar("_Save", bound=Callable[..., Any])


def write_policy(directory: str | Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``meta`` (JSON-compatible; must hold ``policy``) and ``arrays`` into ``directory``:
    each file atomically under a temporary name, never through a symbolic link (a link at
    ``arrays.npz`` or ``policy.json`` is replaced, its target untouched)."""
    from lfdkit import __version__

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    full = {"format": FORMAT, "lfdkit_version": __version__, **meta}
    text = json.dumps(full, indent=2, allow_nan=False) + "\n"  # a ValueError before anything is written
    # each file under a temporary name, then renamed into place (lfdkit.runfolder.replacing_file):
    # never written through a symbolic link, never left half-written
    with replacing_file(d / ARRAYS_FILE) as f:
        np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})
    write_file(d / META_FILE, text.encode("utf-8"))
    return d


class SavedEntries(dict):  # type: ignore[type-arg]
    """The entries of a saved policy file (``policy.json`` or ``arrays.npz``): looking up a
    missing key raises a :class:`DataError` naming the file and the key (``.get`` and ``in``
    behave as for a dict)."""

    def __init__(self, data: Mapping[str, Any] = (), source: str = "", where: str = "",
                 kind: str = "entry"):
        super().__init__(data)
        self.source, self.where, self.kind = source, where, kind

    def __missing__(self, key: str) -> Any:
        raise DataError(f"{self.source}: {self.where}no {self.kind} {key!r} (the saved policy is "
                        f"incomplete; have {sorted(self)})")


def _source(entries: Any, default: str = ARRAYS_FILE) -> str:
    return getattr(entries, "source", "") or default


def _version_tuple(version: str) -> tuple[int, ...] | None:
    m = re.match(r"^(\d+(?:\.\d+)*)", version.strip())
    return tuple(int(x) for x in m.group(1).split(".")) if m else None


def _check_version(path: Path, meta: dict[str, Any]) -> None:
    from lfdkit import __version__

    saved = meta.get("lfdkit_version")
    if saved is None:
        return
    if not isinstance(saved, str):
        raise DataError(f"{path}: 'lfdkit_version' must be a version string, got {json.dumps(saved)}")
    have, got = _version_tuple(__version__), _version_tuple(saved)
    if got is None:
        raise DataError(f"{path}: 'lfdkit_version' {saved!r} is not a version number")
    if have is not None and got > have:
        warnings.warn(f"{path}: saved by lfdkit {saved}, newer than the installed {__version__}; "
                      f"it may not load or predict as it did there", stacklevel=3)


def read_policy_files(directory: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read ``policy.json`` and ``arrays.npz``; a missing or malformed file is a :class:`DataError`.

    ``policy.json`` must be a JSON object of this ``format`` with a ``policy`` mapping (or, for
    an adapted policy, ``adapted`` and ``parts``, :func:`write_adapted`); a newer
    ``lfdkit_version`` than the installed one gives a warning. Both results are
    :class:`SavedEntries`."""
    d = Path(directory)
    meta_path, arrays_path = d / META_FILE, d / ARRAYS_FILE
    if not d.is_dir():
        raise DataError(f"{d}: not a saved policy folder ({'not a folder' if d.exists() else 'no such folder'}; "
                        f"a saved policy is a folder with {META_FILE} and {ARRAYS_FILE})")
    try:  # a regular file of bounded size and depth (no FIFO, no /dev/zero)
        meta = read_json(meta_path, "a saved policy's policy.json")
    except DataError:
        raise
    except (OSError, ValueError) as exc:
        raise DataError(f"{meta_path}: cannot read the saved policy: {exc}") from None
    if not isinstance(meta, dict):
        raise DataError(f"{meta_path}: not an lfdkit policy (a saved policy is a JSON object, "
                        f"got {json.dumps(meta)[:40]})")
    if meta.get("format") != FORMAT:
        raise DataError(f"{meta_path}: not an lfdkit policy this lfdkit reads (format "
                        f"{meta.get('format')!r}, expected {FORMAT!r})")
    _check_version(meta_path, meta)
    if "adapted" in meta:
        _check_adapted(meta_path, meta)
    elif not isinstance(meta.get("policy"), dict):
        raise DataError(f"{meta_path}: 'policy' must be the policy's mapping (with 'type'), got "
                        f"{json.dumps(meta.get('policy'))[:40]}")
    if not arrays_path.is_file():  # never read a FIFO (it blocks) or a device
        raise DataError(f"{arrays_path}: cannot read the saved arrays: "
                        f"{'not a regular file' if arrays_path.exists() else 'no such file'}")
    if not zipfile.is_zipfile(arrays_path):
        raise DataError(f"{arrays_path}: cannot read the saved arrays: not a .npz (zip) archive, "
                        f"the file is truncated or corrupt")
    try:
        # every array header against the file and the limit before np.load allocates
        # (lfdkit.data.npzcheck): a tiny file cannot claim a huge array
        arrays = load_npz(arrays_path)
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        # ValueError also covers object arrays refused by allow_pickle=False; NotImplementedError
        # an unknown zip version or compression method
        raise DataError(f"{arrays_path}: cannot read the saved arrays (truncated or corrupt?): "
                        f"{exc}") from None
    return (SavedEntries(meta, str(meta_path), kind="entry"),
            SavedEntries(arrays, str(arrays_path), kind="array"))


def _int_entry(path: str, where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise DataError(f"{path}: {where} must be an integer >= {minimum}, got {json.dumps(value)}")
    return value


def check_saved_state(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
    """Check the entries of the standard layout that are present (every lfdkit policy writes
    them; a plugin policy may write fewer): ``shapes`` (``N``, ``input_dim``, ``output_dim``),
    the arrays ``X`` (N, d, finite), ``Y`` (N, m, no inf; NaN marks a missing output, but every
    output has a value; each output's scale representable, :mod:`lfdkit.gp.scaling`),
    ``y_mean`` / ``y_std`` (m,) (finite; ``y_std`` in ``[STD_MIN, STD_MAX]``, ``|y_mean| <=
    STD_MAX``; the standardised ``Y`` finite), ``noise_var`` (N, m, finite, >= 0),
    ``outputs`` (one object per output) and that every array holds numbers. The first problem
    is a :class:`DataError` naming the file."""
    mp, ap = _source(meta, META_FILE), _source(arrays, ARRAYS_FILE)
    for key, a in arrays.items():
        if a.dtype.kind not in "fiub":
            raise DataError(f"{ap}: array {key!r} has dtype {a.dtype}, expected numbers")
    shapes = meta.get("shapes")
    N = d = m = None
    if shapes is not None:
        if not isinstance(shapes, dict):
            raise DataError(f"{mp}: 'shapes' must be an object, got {json.dumps(shapes)[:40]}")
        N = _int_entry(mp, "shapes.N", shapes.get("N"), 1) if "N" in shapes else None
        d = _int_entry(mp, "shapes.input_dim", shapes.get("input_dim"), 0) if "input_dim" in shapes else None
        m = _int_entry(mp, "shapes.output_dim", shapes.get("output_dim"), 1) if "output_dim" in shapes else None

    def check(key: str, ndim: int, want: tuple[int | None, ...], what: str) -> np.ndarray | None:
        if key not in arrays:
            return None
        a = arrays[key]
        if a.ndim != ndim or any(w is not None and s != w for s, w in zip(a.shape, want)):
            shape = ", ".join("?" if w is None else str(w) for w in want)
            raise DataError(f"{ap}: array {key!r} ({what}) has shape {a.shape}, expected ({shape}"
                            f"{',' if ndim == 1 else ''}) from {mp}")
        return a

    X = check("X", 2, (N, d), "training inputs")
    if X is not None:
        N, d = X.shape
        if not np.isfinite(X).all():
            raise DataError(f"{ap}: array 'X' (training inputs) has non-finite values")
    Y = check("Y", 2, (N, m), "training outputs")
    if Y is not None:
        N, m = Y.shape
        if np.isinf(Y).any():
            raise DataError(f"{ap}: array 'Y' (training outputs) has infinite values")
        empty = np.flatnonzero(np.isnan(Y).all(axis=0)) if Y.shape[0] else np.zeros(0, dtype=int)
        if empty.size:
            raise DataError(f"{ap}: array 'Y' (training outputs) has no value for output {int(empty[0])} "
                            f"(all NaN)")
        try:
            standardise_outputs(Y, False)  # the scale of each output is representable, as at fit time
        except DataError as exc:
            raise DataError(f"{ap}: array 'Y' (training outputs): {exc}") from None
    scaling = {}
    for key in ("y_mean", "y_std"):
        a = check(key, 1, (m,), "output standardisation")
        if a is None:
            continue
        m = a.shape[0]
        if not np.isfinite(a).all() or (key == "y_std" and not (a > 0).all()):
            raise DataError(f"{ap}: array {key!r} (output standardisation) must be finite"
                            f"{' and > 0' if key == 'y_std' else ''}, got {a.tolist()}")
        # the range fit can give (lfdkit.gp.scaling): a std of 1e300 would make every variance inf
        lo, hi = (STD_MIN, STD_MAX) if key == "y_std" else (-STD_MAX, STD_MAX)
        if not ((a >= lo) & (a <= hi)).all():
            raise DataError(f"{ap}: array {key!r} (output standardisation) must lie in [{lo:.3g}, {hi:.3g}] "
                            f"(variances in the output units are not representable beyond), got {a.tolist()}")
        scaling[key] = a
    if Y is not None and len(scaling) == 2:
        with np.errstate(all="ignore"):
            Z = (Y - scaling["y_mean"]) / scaling["y_std"]
        if np.isinf(Z).any():
            raise DataError(f"{ap}: the standardised training outputs (Y - y_mean) / y_std overflow; "
                            f"'y_mean' / 'y_std' do not fit 'Y'")
    nv = check("noise_var", 2, (N, m), "per-sample noise variances")
    if nv is not None and not (np.isfinite(nv).all() and (nv >= 0).all()):
        raise DataError(f"{ap}: array 'noise_var' (per-sample noise variances) must be finite and >= 0")
    outputs = meta.get("outputs")
    if outputs is not None or "outputs" in meta:
        if not isinstance(outputs, list) or not all(isinstance(o, dict) for o in outputs):
            raise DataError(f"{mp}: 'outputs' must be a list of objects (one per output), got "
                            f"{json.dumps(outputs)[:40]}")
        if m is not None and len(outputs) != m:
            raise DataError(f"{mp}: 'outputs' describes {len(outputs)} outputs but the policy has "
                            f"{m} (array 'Y' in {ap} / shapes.output_dim)")


def _for_load_state(meta: SavedEntries) -> SavedEntries:
    """``meta`` with each ``outputs`` entry a :class:`SavedEntries` naming ``outputs[j]``."""
    out = SavedEntries(meta, meta.source, kind="entry")
    if isinstance(meta.get("outputs"), list):
        out["outputs"] = [SavedEntries(o, meta.source, f"outputs[{j}]: ", "entry")
                          for j, o in enumerate(meta["outputs"])]
    return out


def saved_raw(arrays: Mapping[str, np.ndarray], key: str, params: Iterable["Parameter"]) -> np.ndarray:
    """The raw vector ``arrays[key]`` (written by ``pack_raw`` / ``get_raw``) for ``params``,
    flat float64, checked to hold exactly their number of values, all finite
    (:class:`DataError` naming ``arrays.npz`` and the key otherwise)."""
    raw = np.asarray(arrays[key], dtype=np.float64).reshape(-1)
    size = sum(int(p.size) for p in params)
    if raw.size != size:
        raise DataError(f"{_source(arrays)}: array {key!r} holds {raw.size} raw values, the saved "
                        f"parameters take {size}")
    if not np.isfinite(raw).all():
        raise DataError(f"{_source(arrays)}: array {key!r} has non-finite raw values {raw.tolist()}")
    return raw


def write_input_schema(directory: str | Path, schema: InputSchema | None) -> None:
    """Write ``schema`` to ``directory/inputs.json``; with ``None`` remove a stale one, so that a
    policy saved over another never inherits its inputs."""
    path = Path(directory) / INPUTS_FILE
    if schema is None:
        path.unlink(missing_ok=True)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    write_file(path, (json.dumps(schema.to_json(), indent=2) + "\n").encode("utf-8"))  # never through a link


def read_input_schema(directory: str | Path) -> InputSchema | None:
    """The schema in ``directory/inputs.json`` (None without the file); malformed: :class:`DataError`."""
    path = Path(directory) / INPUTS_FILE
    if not path.exists():
        return None
    try:
        return InputSchema.from_json(read_json(path, "a saved policy's inputs.json"))
    except (OSError, ValueError, TypeError, KeyError, LfdkitError) as exc:
        raise DataError(f"{path}: cannot read the saved input schema: {_one_line(exc)}") from None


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


def _adapted_types() -> list[str]:
    """The registered adaptation types that can restore the policies they make: an adapted
    policy (``policy.json`` with ``adapted: {type: ...}``) is reloaded by its adaptation's spec,
    ``AdaptationSpec.restore(saved, arrays, parts)`` (:class:`lfdkit.spec.kinds.AdaptationSpec`)."""
    from lfdkit.registry import get_registry
    from lfdkit.spec.kinds import AdaptationSpec

    return sorted(name for name, e in get_registry().entries["adaptation"].items()
                  if issubclass(e.spec_class, AdaptationSpec))


def _check_adapted(path: Path, meta: Mapping[str, Any]) -> None:
    """``adapted`` is ``{type: a registered adaptation type, ...}``; ``parts`` a non-empty list of
    sub-folder names (relative, inside the folder)."""
    spec = meta.get("adapted")
    if not isinstance(spec, dict) or spec.get("type") not in _adapted_types():
        from lfdkit.registry import get_registry

        clash = (get_registry().conflict_message("adaptation", spec.get("type"))
                 if isinstance(spec, dict) else None)
        if clash is not None:
            raise DataError(f"{path}: 'adapted': {clash}")
        raise DataError(f"{path}: 'adapted' must be an object with 'type' one of {_adapted_types()}, "
                        f"got {json.dumps(spec)[:60]}")
    parts = meta.get("parts")
    if (not isinstance(parts, list) or not parts
            or not all(isinstance(p, str) and Path(p).parts and not Path(p).is_absolute()
                       and ".." not in Path(p).parts
                       for p in parts)):
        raise DataError(f"{path}: 'parts' must be a non-empty list of sub-folders holding the wrapped "
                        f"policies (e.g. [\"base\"]), got {json.dumps(parts)[:60]}")


def write_adapted(directory: str | Path, spec: dict[str, Any], arrays: dict[str, np.ndarray],
                  parts: Mapping[str, Any]) -> Path:
    """Save an adapted policy: each wrapped policy of ``parts`` (sub-folder name -> policy) with
    :func:`save_policy` (recursively, in the format of this module) into ``directory/NAME``, then
    ``policy.json`` with ``adapted`` (``spec``, with its ``type``) and ``parts``, and ``arrays``."""
    d = Path(directory)
    for name, policy in parts.items():  # each a lfdkit.contracts.Policy: it saves
        save_policy(policy, d / name)
    return write_policy(d, {"adapted": spec, "parts": list(parts)}, arrays)


def _load_adapted(directory: Path, meta: SavedEntries, arrays: SavedEntries) -> Any:
    """Load the wrapped policies and restore the adapted one through its adaptation's spec
    (``AdaptationSpec.restore``), attributed to that adaptation (:mod:`lfdkit.attribution`)."""
    from lfdkit.attribution import component_errors
    from lfdkit.registry import get_registry

    spec = SavedEntries(meta["adapted"], meta.source, "adapted: ", "entry")
    parts = [load_policy(directory / name) for name in meta["parts"]]
    adaptation = get_registry().get("adaptation", spec["type"]).spec_class  # an AdaptationSpec (checked)
    where = directory / META_FILE
    with component_errors("load", "adaptation", spec["type"]):
        try:
            return adaptation.restore(spec, arrays, parts)
        except DataError as exc:
            if str(exc).startswith(str(directory)):
                raise
            raise DataError(f"{where}: cannot restore the saved {spec['type']!r} adaptation: "
                            f"{_one_line(exc)}") from None
        except (LfdkitError, KeyError, IndexError, TypeError, ValueError) as exc:  # bad saved data
            raise DataError(f"{where}: cannot restore the saved {spec['type']!r} adaptation from it and "
                            f"{ARRAYS_FILE}: {_one_line(exc)}") from None


def _one_line(exc: BaseException) -> str:
    """``exc`` as one line: a :class:`~lfdkit.errors.SpecError`'s problems joined with ``; ``
    (a saved policy's error is one line naming the file)."""
    problems = getattr(exc, "problems", None)
    lines = list(problems) if problems else str(exc).splitlines()
    text = "; ".join(line.strip() for line in lines if line.strip()) or type(exc).__name__
    return text.replace("\r", "\\r").replace("\n", "\\n")  # a newline inside a key or value


def load_policy(directory: str | Path) -> Any:
    """Build the saved policy through ``lfdkit.build("policy", spec)`` and restore its state,
    with its ``input_schema`` when ``inputs.json`` is there (checked against the input width).

    An adapted policy (``adapted`` in ``policy.json``, written by :func:`write_adapted`) loads its
    wrapped policies from their sub-folders (``parts``) and re-applies the adaptation."""
    import lfdkit

    meta, arrays = read_policy_files(directory)
    check_saved_state(meta, arrays)
    where = Path(directory) / META_FILE
    if "adapted" in meta:
        policy = _load_adapted(Path(directory), meta, arrays)
        return _with_schema(policy, directory)
    from lfdkit.attribution import component_errors

    name = str(meta["policy"].get("type"))
    with component_errors("load", "policy", name):  # what else escapes is the policy's (or kernel's) bug
        try:
            policy = lfdkit.build("policy", dict(meta["policy"]))
        except (LfdkitError, ValueError, TypeError, KeyError, IndexError, RuntimeError) as exc:
            # a tampered mapping: a SpecError, or a component's own check (e.g. a value out of bounds)
            raise DataError(f"{where}: policy: {_one_line(exc)}") from None
        try:
            policy.load_state(_for_load_state(meta), arrays, lambda spec: lfdkit.build("kernel", spec))
        except DataError as exc:
            if str(exc).startswith(str(Path(directory))):
                raise
            raise DataError(f"{where}: cannot restore the saved policy: {_one_line(exc)}") from None
        except (LfdkitError, KeyError, IndexError, TypeError, ValueError, RuntimeError) as exc:
            # whatever check_saved_state cannot see (e.g. a kernel spec the build refuses)
            detail = f"missing entry {exc}" if type(exc) is KeyError else _one_line(exc)
            raise DataError(f"{where}: cannot restore the saved {name!r} policy "
                            f"from it and {ARRAYS_FILE}: {detail}") from None
    return _with_schema(policy, directory)


def saved_component(directory: str | Path) -> tuple[str, str]:
    """(kind, type name) of the component whose code a policy loaded from ``directory`` runs (for
    attributing its errors, :mod:`lfdkit.attribution`): ``("adaptation", type)`` for an adapted
    policy, ``("policy", type)`` otherwise; ``("policy", "?")`` when the file does not say."""
    try:
        meta = read_json(Path(directory) / META_FILE, "a saved policy's policy.json")
    except (OSError, ValueError, LfdkitError):
        return ("policy", "?")
    adapted, spec = meta.get("adapted"), meta.get("policy")
    if isinstance(adapted, dict) and isinstance(adapted.get("type"), str):
        return ("adaptation", adapted["type"])
    if isinstance(spec, dict) and isinstance(spec.get("type"), str):
        return ("policy", spec["type"])
    return ("policy", "?")


def _with_schema(policy: Any, directory: str | Path) -> Any:
    """``policy`` with the ``input_schema`` of ``directory/inputs.json`` (when there), checked
    against its input width."""
    schema = read_input_schema(directory)
    if schema is not None:
        width = getattr(policy, "input_dim", None)
        if width and schema.width != width:
            raise DataError(f"{Path(directory) / INPUTS_FILE}: the inputs {schema.names} take {schema.width} "
                            f"columns but the policy was fitted on {width}")
        policy.input_schema = schema
    return policy
