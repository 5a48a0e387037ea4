"""A corrupt saved policy given to ``adapt: product with_policies`` stops the run with one line
naming the file (lfdkit.persist.load_policy is the loader), no traceback."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit import cli
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import DataError

TASK = """\
name: product
demonstrations: {type: files, paths: ["demos/*.npz"]}
outputs: [y]
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.3, variance: 1.0}
  noise: 0.0001
  optimize: false
evaluate: {protocol: none}
report: {plots: false}
"""


@pytest.fixture(scope="module")
def task(tmp_path_factory) -> Path:
    """A task and a policy it saved (``first/policy``)."""
    base = tmp_path_factory.mktemp("task")
    (base / "demos").mkdir()
    for k in range(3):
        t = np.linspace(0.0, 2.0 + k, 15)
        write_npz(Demonstration(f"d{k}", t, {"y": np.sin(2 * np.pi * t / t[-1])}), base / "demos" / f"d{k}.npz")
    path = base / "task.yaml"
    path.write_text(TASK)
    lfdkit.run(path, out=base / "first")
    return path


def _corrupt(folder: Path, how: str) -> None:
    if how == "npz_truncated":
        (folder / "arrays.npz").write_bytes((folder / "arrays.npz").read_bytes()[:500])
    elif how == "json_list":
        (folder / "policy.json").write_text("[1, 2]")
    elif how == "X_missing":
        with np.load(folder / "arrays.npz") as z:
            arrays = {k: z[k] for k in z.files if k != "X"}
        np.savez(folder / "arrays.npz", **arrays)
    elif how == "outputs_short":
        meta = json.loads((folder / "policy.json").read_text())
        meta["outputs"] = []
        (folder / "policy.json").write_text(json.dumps(meta))


@pytest.mark.parametrize("how, match", [
    ("npz_truncated", r"bad/arrays\.npz: cannot read the saved arrays"),
    ("json_list", r"bad/policy\.json: not an lfdkit policy"),
    ("X_missing", r"bad/arrays\.npz: no array 'X'"),
    ("outputs_short", r"bad/policy\.json: 'outputs' describes 0 outputs but the policy has 1"),
])
def test_product_with_a_corrupt_saved_policy(task, tmp_path, capsys, how, match):
    bad = task.parent / f"bad_{how}" / "bad"
    shutil.copytree(task.parent / "first" / "policy", bad)
    _corrupt(bad, how)
    text = TASK.replace("evaluate:", f"adapt: [{{type: product, with_policies: [bad_{how}/bad]}}]\nevaluate:")
    path = task.parent / f"task_{how}.yaml"
    path.write_text(text)
    with pytest.raises(DataError, match=match):
        lfdkit.run(path, out=tmp_path / "out")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out2")]) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and last.startswith("lfdkit: error: ") and str(bad) in last
