"""``lfdkit plot POLICY_DIR --at name=value ...``: a saved policy's mean and 95% band over the
phase, at chosen values of its other inputs (task variables).

The phase (input ``phase``, or ``t``) runs along the x axis; every other input takes the values
given with ``--at``: one curve per combination of the values (``--at goal_y=-0.2,0,0.2`` draws
three). Output names and units come from the run folder's ``report.json`` beside the policy
folder when there (``outputs``, ``units``), else ``--outputs`` or ``output 1..m``.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lfdkit.errors import DataError, LfdkitError  # noqa: E402

Z95 = 1.959963984540054
#: at most this many curves (combinations of ``--at`` values) in one plot
MAX_CURVES = 12


def parse_at(items: Sequence[str]) -> dict[str, list[str]]:
    """``["size=3,4", "letter=G"]`` -> ``{"size": ["3", "4"], "letter": ["G"]}`` (values as text)."""
    out: dict[str, list[str]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not name or not values.strip():
            raise LfdkitError(f"--at {item!r}: expected NAME=VALUE[,VALUE...]")
        if name in out:
            raise LfdkitError(f"--at {name}: given twice; list its values once, separated by commas")
        vals = [v.strip() for v in values.split(",")]
        if any(not v for v in vals):
            raise LfdkitError(f"--at {item!r}: empty value")
        out[name] = vals
    return out


def _value(var: Any, text: str) -> Any:
    """One ``--at`` value of ``var`` (a :class:`~lfdkit.inputs.Variable`) from its text."""
    if var.type == "categorical":
        levels = list(var.levels or ())
        if text not in levels:
            raise LfdkitError(f"--at {var.name}={text}: not one of its levels {levels}")
        return text
    try:
        x = float(text)
    except ValueError:
        raise LfdkitError(f"--at {var.name}={text}: expected a number ({var.type} input)") from None
    if not np.isfinite(x):
        raise LfdkitError(f"--at {var.name}={text}: expected a finite number")
    if var.type == "integer":
        if not x.is_integer():
            raise LfdkitError(f"--at {var.name}={text}: {var.name!r} is an integer input")
        return int(x)
    return x


def _run_report(policy_dir: Path) -> Mapping[str, Any]:
    path = policy_dir.parent / "report.json"
    from lfdkit.safeio import read_json

    try:
        data = read_json(path, "a run's report.json") if path.is_file() else {}
    except (OSError, ValueError, LfdkitError):
        return {}
    return data if isinstance(data, dict) else {}


def plot_saved_policy(policy_dir: str | Path, at: Mapping[str, Sequence[str]], out: str | Path,
                      outputs: Sequence[str] | None = None, n: int = 200, dpi: int = 120,
                      overwrite: bool = False) -> Path:
    """Plot the policy saved in ``policy_dir`` over its phase at the ``at`` values; returns ``out``.

    Args:
        at: input name -> values as text (:func:`parse_at`), every input but the phase.
        out: the PNG to write; an existing file is refused unless ``overwrite``.
        outputs: names of the m outputs (default: the run's report.json, else ``output k``).
        n: phase samples in [0, 1].
    Raises:
        LfdkitError: a missing/unknown input, a value that does not fit its input, an SE(3)
            input (not drawable this way), or an existing ``out``.
        DataError: the policy folder cannot be loaded.
    """
    from lfdkit.attribution import component_errors
    from lfdkit.persist import load_policy, saved_component

    policy_dir = Path(policy_dir)
    out = Path(out)
    if out.exists() and not overwrite:
        raise LfdkitError(f"--out {out}: exists; choose another file or pass --overwrite")
    if out.suffix.lower() != ".png":
        raise LfdkitError(f"--out {out}: expected a .png file name")
    policy = load_policy(policy_dir)
    schema = getattr(policy, "input_schema", None)
    if schema is None:
        raise DataError(f"{policy_dir}: has no inputs.json, so its inputs cannot be named")
    names = schema.names
    axis = "phase" if "phase" in names else ("t" if "t" in names else None)
    if axis is None:
        raise LfdkitError(f"{policy_dir}: the policy has no 'phase' (or 't') input to plot along; inputs: {names}")
    by_name = {v.name: v for v in schema.variables}
    unknown = sorted(set(at) - set(names))
    if unknown:
        raise LfdkitError(f"--at {unknown[0]}: the policy has no such input; its inputs: {', '.join(names)}")
    if axis in at:
        raise LfdkitError(f"--at {axis}: the {axis} runs along the x axis; give only the other inputs")
    for v in schema.variables:
        if v.type == "se3":
            raise LfdkitError(f"input {v.name!r} is an SE(3) pose: lfdkit plot draws policies whose other "
                              "inputs are real, integer or categorical")
    missing = [name for name in names if name != axis and name not in at]
    if missing:
        hints = [f"{m}=" + ("|".join(by_name[m].levels or ()) if by_name[m].type == "categorical" else "VALUE")
                 for m in missing]
        raise LfdkitError(f"give a value for every input but {axis}: missing --at {' --at '.join(hints)}")
    others = [name for name in names if name != axis]
    values = {name: [_value(by_name[name], t) for t in at[name]] for name in others}
    combos = list(itertools.product(*(values[name] for name in others)))
    if len(combos) > MAX_CURVES:
        raise LfdkitError(f"--at: {len(combos)} combinations of values; at most {MAX_CURVES} curves per plot")
    s = np.linspace(0.0, 1.0, n)
    preds = []
    for combo in combos:
        query: dict[str, Any] = {axis: s, **dict(zip(others, combo))}
        with component_errors("plot", *saved_component(policy_dir)):  # lfdkit.attribution
            p = policy.predict(query)
        preds.append((combo, np.asarray(p.mean), np.asarray(p.var)))
    m = preds[0][1].shape[1]
    report = _run_report(policy_dir)
    names_out = list(outputs) if outputs else list(report.get("outputs") or [])
    if len(names_out) != m:
        if outputs:
            raise LfdkitError(f"--outputs: {len(outputs)} names for a policy of {m} outputs")
        names_out = [f"output {k + 1}" for k in range(m)]
    units = report.get("units") if isinstance(report.get("units"), dict) else {}
    fig, axes = plt.subplots(m, 1, figsize=(7, 2.6 * m), squeeze=False, sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key().get("color", ["C0"])
    for k, (combo, mean, var) in enumerate(preds):
        label = ", ".join(f"{name}={val}" for name, val in zip(others, combo)) or "policy"
        c = colors[k % len(colors)]
        for j in range(m):
            ax = axes[j, 0]
            sd = np.sqrt(np.maximum(var[:, j], 0.0))
            ax.fill_between(s, mean[:, j] - Z95 * sd, mean[:, j] + Z95 * sd, color=c, alpha=0.18, lw=0)
            ax.plot(s, mean[:, j], color=c, lw=1.6, label=label if j == 0 else None)
    for j in range(m):
        unit = units.get(names_out[j]) if isinstance(units, dict) else None
        axes[j, 0].set_ylabel(f"{names_out[j]} ({unit})" if unit else names_out[j])
        axes[j, 0].grid(alpha=0.3)
    axes[-1, 0].set_xlabel(f"{axis} (1)" if axis == "phase" else f"{axis} (s)")
    axes[0, 0].set_title(f"{policy_dir}: mean and 95% band", fontsize=10)
    if others:
        axes[0, 0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=dpi)
    except OSError as exc:
        raise LfdkitError(f"--out {out}: cannot write it: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return out
