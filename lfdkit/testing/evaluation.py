"""Metric and evaluation-protocol contract checks (:class:`lfdkit.contracts.Metric`,
:class:`lfdkit.contracts.EvaluationProtocol`), reusable by any plugin package::

    from lfdkit.testing import check_metric, check_protocol

    def test_my_metric():
        check_metric(MaxError())

    def test_my_protocol(tmp_path):                   # the package must be installed (registered)
        check_protocol("last_out", tmp_path)

:func:`check_metric` (each failure an ``AssertionError`` saying which): ``name`` is a non-empty
string, ``unit`` None or a string, ``goal`` ``min``, ``max`` or a number, ``needs_variance`` a
bool; ``score(y_true, prediction)`` is a finite float, the same
twice, and modifies neither argument; ``per_output`` has shape (m,), is finite, and for one
output equals ``score``.

:func:`check_protocol` writes example demonstrations and a small task file using the protocol
(``evaluate.protocol: NAME``; ``metrics: [rmse, nlpd]`` when it ``uses`` metrics), runs it twice with ``lfdkit.run``
and checks: it is registered under its ``name``; ``uses`` lists only known ``evaluate``
settings; both runs succeed and give the same metrics; it recorded at least one metric; every
metric is a finite number (or a list of them); the run folder holds only the recorded outputs.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.testing._common import assert_finite_metrics, example_demonstrations, protocol_members

#: the ``evaluate`` settings a protocol may declare in ``uses``
KNOWN_SETTINGS = frozenset({"test", "test_fraction", "stratify", "variants", "splits", "metrics",
                            "test_alignment"})


class _Prediction:
    def __init__(self, mean: np.ndarray, var: np.ndarray):
        self.mean, self.var = mean, var
        self.latent_var, self.noise_var = var, np.zeros_like(var)
        self.cov = self.latent_cov = self.white_var = None


def check_metric(metric: Any, seed: int = 0) -> None:
    """Run the metric contract on the metric object ``metric`` (what the plugin's
    ``lfdkit_register_metrics`` returns)."""
    from lfdkit.contracts import Metric

    name = getattr(metric, "name", None)
    assert isinstance(name, str) and name, f"metric {metric!r}: name must be a non-empty string, got {name!r}"
    where = f"metric {name!r}"
    if not isinstance(metric, Metric):
        missing = sorted(m for m in protocol_members(Metric) if not hasattr(metric, m))
        raise AssertionError(f"{where}: lacks {', '.join(missing)} of lfdkit.contracts.Metric (subclass "
                             "lfdkit.plugin.Metric for the defaults)")
    unit = getattr(metric, "unit", None)
    assert unit is None or isinstance(unit, str), f"{where}: unit must be None or a string, got {unit!r}"
    goal = getattr(metric, "goal", "min")
    assert goal in ("min", "max") or (isinstance(goal, (int, float)) and not isinstance(goal, bool)
                                      and math.isfinite(goal)), \
        f"{where}: goal must be 'min', 'max' or a finite number, got {goal!r}"
    assert isinstance(getattr(metric, "needs_variance", False), bool), f"{where}: needs_variance must be a bool"
    rng = np.random.default_rng(seed)
    n, m = 40, 3
    y = rng.standard_normal((n, m))
    pred = _Prediction(y + 0.3 * rng.standard_normal((n, m)), np.exp(rng.uniform(-2.0, 0.5, (n, m))))
    copies = (y.copy(), pred.mean.copy(), pred.var.copy())
    first = metric.score(y, pred)
    assert isinstance(first, (float, np.floating)) and math.isfinite(float(first)), \
        f"{where}: score() returned {first!r}, not a finite float"
    assert float(metric.score(y, pred)) == float(first), f"{where}: score() is not deterministic"
    assert np.array_equal(y, copies[0]) and np.array_equal(pred.mean, copies[1]) and \
        np.array_equal(pred.var, copies[2]), f"{where}: score() modified its arguments"
    per = np.asarray(metric.per_output(y, pred), dtype=np.float64)
    assert per.shape == (m,), f"{where}: per_output() has shape {per.shape}, expected {(m,)}"
    assert np.all(np.isfinite(per)), f"{where}: per_output() has non-finite values"
    one = _Prediction(pred.mean[:, :1], pred.var[:, :1])
    single = float(metric.score(y[:, :1], one))
    np.testing.assert_allclose(np.asarray(metric.per_output(y[:, :1], one), dtype=np.float64), [single],
                               rtol=1e-12, atol=1e-12, err_msg=f"{where}: per_output of one output != score")


_TASK = """\
name: protocol-contract
seed: 3
demonstrations:
  type: files
  paths: ["demos/*.npz"]
outputs: [x, y]
policy:
  type: gp
  kernel: {{type: se, lengthscale: 0.2}}
  noise: 0.01
  optimize: false
evaluate:
  protocol: {name}
{metrics}{extra}report:
  plots: false
"""


def _files(base: Path) -> set[str]:
    return {str((Path(r) / f).relative_to(base)) for r, _d, fs in os.walk(base) for f in fs}


def check_protocol(protocol: Any, directory: str | Path | None = None, evaluate: str = "") -> dict[str, Any]:
    """Run the protocol contract on the registered protocol ``protocol`` (its name, or the
    object its hook returns). ``evaluate``: extra YAML lines of the ``evaluate`` section (each
    indented by two spaces, e.g. ``"  holdout: {demo: [3]}\\n"``). Returns the first run's metrics."""
    from lfdkit.contracts import EvaluationProtocol
    from lfdkit.data.formats import write_npz
    from lfdkit.registry import get_registry

    name = protocol if isinstance(protocol, str) else getattr(protocol, "name", None)
    assert isinstance(name, str) and name, f"protocol {protocol!r}: name must be a non-empty string"
    where = f"protocol {name!r}"
    entry = get_registry().entries["protocol"].get(name)
    assert entry is not None, f"{where} is not registered (install the package that provides it)"
    obj = entry.component
    assert isinstance(obj, EvaluationProtocol), f"{where}: lacks run() (lfdkit.contracts.EvaluationProtocol)"
    unknown = set(getattr(obj, "uses", ()) or ()) - KNOWN_SETTINGS
    assert not unknown, f"{where}: uses names unknown evaluate settings {sorted(unknown)}"
    import lfdkit

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(directory) if directory is not None else Path(tmp)
        (base / "demos").mkdir(parents=True, exist_ok=True)
        for d in example_demonstrations(n_demos=4, n=20):
            write_npz(d, base / "demos" / f"{d.name}.npz")
        task = base / "task.yaml"
        uses_metrics = "metrics" in set(getattr(obj, "uses", ()) or ())
        task.write_text(_TASK.format(name=name, extra=evaluate,
                                     metrics="  metrics: [rmse, nlpd]\n" if uses_metrics else ""))
        reports = []
        for k in range(2):
            out = base / f"run{k}"
            reports.append(lfdkit.run(task, out=out))
            recorded = set(reports[-1]["artifacts"]) | {"report.json"}
            stray = sorted(f for f in _files(out) if f not in recorded and not f.startswith(".lfdkit")
                           and not any(f.startswith(a.rstrip("/") + "/") for a in recorded if a.endswith("/")))
            assert not stray, f"{where}: the run wrote files that are not recorded outputs: {stray[:5]}"
        metrics = reports[0]["metrics"]
        assert metrics, f"{where}: run() recorded no metrics"
        assert_finite_metrics(metrics, f"{where}: run()")
        assert json.dumps(metrics, sort_keys=True) == json.dumps(reports[1]["metrics"], sort_keys=True), \
            f"{where}: two runs with the same seed gave different metrics"
    return dict(metrics)
