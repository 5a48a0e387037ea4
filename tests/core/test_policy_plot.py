"""lfdkit plot (lfdkit.report.policy_plot): a saved policy drawn at chosen task-variable values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.errors import LfdkitError
from lfdkit.inputs import InputSchema, Variable
from lfdkit.persist import save_policy
from lfdkit.report.policy_plot import parse_at, plot_saved_policy


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import lfdkit

    rng = np.random.default_rng(0)
    demos = []
    for k, (h, side) in enumerate([(1.0, "left"), (2.0, "right"), (3.0, "left")]):
        t = np.linspace(0.0, 2.0, 30)
        s = t / t[-1]
        demos.append(Demonstration(f"d{k}", t, {"x": h * np.sin(np.pi * s) + 0.01 * rng.standard_normal(30)},
                                   attrs={"h": h, "side": side}))
    schema = InputSchema([Variable("phase"), Variable("h"), Variable("side", "categorical", ("left", "right"))])
    X, Y = schema.design(Dataset(demos), ["x"])
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": [0.3, 1.0, 1.0]},
                                     "optimize": False})
    policy.fit(X, Y)
    policy.input_schema = schema
    root = tmp_path_factory.mktemp("run")
    save_policy(policy, root / "policy")
    (root / "report.json").write_text('{"outputs": ["x"], "units": {"x": "m"}}')
    return root / "policy"


def test_parse_at() -> None:
    assert parse_at(["h=1,2", "side=left"]) == {"h": ["1", "2"], "side": ["left"]}
    for bad in (["h"], ["=1"], ["h="], ["h=1,"]):
        with pytest.raises(LfdkitError):
            parse_at(bad)
    with pytest.raises(LfdkitError, match="twice"):
        parse_at(["h=1", "h=2"])


def test_plot_writes_a_png_and_never_overwrites(policy_dir: Path, tmp_path: Path) -> None:
    out = plot_saved_policy(policy_dir, parse_at(["h=1.5,2.5", "side=left,right"]), tmp_path / "p.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out.write_bytes(b"mine")
    with pytest.raises(LfdkitError, match="exists"):
        plot_saved_policy(policy_dir, parse_at(["h=1", "side=left"]), out)
    assert out.read_bytes() == b"mine"


@pytest.mark.parametrize("at, message", [
    (["h=1"], "missing --at side=left|right"),
    (["h=1", "side=up"], "not one of its levels"),
    (["h=abc", "side=left"], "expected a number"),
    (["h=1", "side=left", "width=2"], "no such input"),
    (["phase=0.5", "h=1", "side=left"], "x axis"),
])
def test_plot_names_what_is_wrong(policy_dir: Path, tmp_path: Path, at: list[str], message: str) -> None:
    with pytest.raises(LfdkitError, match=message.replace("|", r"\|")):
        plot_saved_policy(policy_dir, parse_at(at), tmp_path / "p.png")
    assert not (tmp_path / "p.png").exists()


def test_cli_plot(policy_dir: Path, tmp_path: Path) -> None:
    from lfdkit.cli import main

    out = tmp_path / "cli.png"
    assert main(["plot", str(policy_dir), "--at", "h=2", "--at", "side=right", "--out", str(out)]) == 0
    assert out.is_file()
    assert main(["plot", str(policy_dir), "--at", "h=2", "--out", str(tmp_path / "x.png")]) == 2
    assert not (tmp_path / "x.png").exists()
