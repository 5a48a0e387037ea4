"""Conflicting type names break only what uses them; a plugin can be switched off by name;
third-party protocols and metrics registered by hook are used from a task file
(lfdkit.registry, lfdkit.plugins, lfdkit.cli, lfdkit.evaluation)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from test_plugin_errors import pip_install, run_cli

from lfdkit.registry import Entry, Registry

DUP_SRC = '''
from typing import ClassVar, Literal

from lfdkit.plugin import Command, KernelSpec, hookimpl


class DupSpec(KernelSpec):
    """The kernel 'dup' of PACKAGE (a squared exponential)."""
    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["dup"] = "dup"
    lengthscale: float = 1.0
    variance: float = 1.0

    def build(self):
        from lfdkit.gp.kernels.stationary import SE
        return SE(lengthscale=self.lengthscale, variance=self.variance, **self.common_kwargs())


def _run(args):
    print("PACKAGE says hi")
    return 0


@hookimpl
def lfdkit_register_kernels():
    return [DupSpec]


@hookimpl
def lfdkit_register_commands():
    return [Command("dupcmd", "a command both packages claim", lambda parser: None, _run),
            Command("only-PACKAGE", "a command of one package", lambda parser: None, _run)]
'''


def _pyproject(dist: str, version: str, ep: str, module: str) -> str:
    return f'''
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "{version}"

[project.entry-points.lfdkit]
{ep} = "{module}"
'''


@pytest.fixture(scope="module")
def two_claimants(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """``lfdkit-dupa 1.0`` and ``lfdkit-dupb 2.0``, both registering kernel 'dup' and command 'dupcmd'."""
    return [pip_install(tmp_path_factory.mktemp(name), f"lfdkit_{name}", DUP_SRC.replace("PACKAGE", name),
                        _pyproject(f"lfdkit-{name}", version, name, f"lfdkit_{name}"))
            for name, version in (("dupa", "1.0"), ("dupb", "2.0"))]


def test_registry_keeps_a_doubly_claimed_name_out_and_names_both() -> None:
    reg = Registry()

    class A: ...

    class B: ...

    reg.add(Entry("kernel", "se", A, "lfdkit.builtins.kernels", "lfdkit", "0.1.0"))
    reg.add(Entry("kernel", "se", B, "other.plugin", "other-pkg", "2.0"))
    reg.add(Entry("kernel", "rq", A, "lfdkit.builtins.kernels", "lfdkit", "0.1.0"))
    assert reg.names("kernel") == ["rq"]
    msg = reg.conflict_message("kernel", "se")
    assert msg is not None and "lfdkit 0.1.0" in msg and "other-pkg 2.0" in msg and "--disable-plugin" in msg
    with pytest.raises(Exception, match="other-pkg 2.0"):
        reg.get("kernel", "se")
    assert reg.get("kernel", "rq").spec_class is A


def test_lfdkit_plugins_works_and_shows_both_packages(two_claimants: list[Path]) -> None:
    res = run_cli("plugins", site=two_claimants)
    assert res.returncode == 0, res.stderr
    conflicts = res.stdout.split("conflicts (", 1)[1]
    kernel_line = next(line for line in conflicts.splitlines() if "kernel type 'dup'" in line)
    assert "lfdkit-dupa 1.0" in kernel_line and "lfdkit-dupb 2.0" in kernel_line
    command_line = next(line for line in conflicts.splitlines() if "command 'dupcmd'" in line)
    assert "lfdkit-dupa 1.0" in command_line and "lfdkit-dupb 2.0" in command_line
    rows = [line.split() for line in res.stdout.splitlines()]
    assert ["command", "only-dupa", "lfdkit-dupa", "1.0"] in [r[:4] for r in rows]  # plugin commands listed


def test_unrelated_task_runs_and_a_task_using_the_name_names_both(two_claimants: list[Path], task_file: Path,
                                                                 tmp_path: Path) -> None:
    res = run_cli("run", str(task_file), "--out", str(tmp_path / "ok"), "--quiet", site=two_claimants)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "ok" / "report.json").exists()
    assert run_cli("only-dupb", site=two_claimants).stdout.strip() == "dupb says hi"
    task_file.write_text(task_file.read_text().replace("type: se\n", "type: dup\n"))
    res = run_cli("validate", str(task_file), site=two_claimants)
    assert res.returncode == 1 and "Traceback" not in res.stdout + res.stderr
    (line,) = res.stdout.splitlines()
    assert "policy.kernel: kernel type 'dup' is registered by lfdkit-dupa 1.0" in line
    assert "and by lfdkit-dupb 2.0" in line


@pytest.mark.parametrize("how", ["option", "option=", "env-dist"])
def test_one_plugin_can_be_switched_off_by_name(two_claimants: list[Path], task_file: Path, how: str) -> None:
    task_file.write_text(task_file.read_text().replace("type: se\n", "type: dup\n"))
    args, env = {"option": (["--disable-plugin", "dupb"], {}),
                 "option=": (["--disable-plugin=dupb"], {}),
                 "env-dist": ([], {"LFDKIT_DISABLE_PLUGINS": "somethingelse, lfdkit-dupb"})}[how]
    res = run_cli(*args, "validate", str(task_file), site=two_claimants, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    listing = run_cli(*args, "plugins", site=two_claimants, env=env).stdout
    rows = [line.split() for line in listing.split("\n\n")[0].splitlines()]
    assert not [r for r in rows if "lfdkit-dupb" in r] and "conflicts" not in listing
    assert ["command", "dupcmd", "lfdkit-dupa", "1.0"] in [r[:4] for r in rows]  # the other's command is back
    assert "disabled: " in listing and "dupb" in listing.split("disabled: ")[1]


def test_disabling_in_process_leaves_no_trace(two_claimants: list[Path], capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from lfdkit import cli

    monkeypatch.delenv("LFDKIT_DISABLE_PLUGINS", raising=False)
    assert cli.main(["--disable-plugin", "nothing-installed", "plugins"]) == 0
    assert "disabled: nothing-installed" in capsys.readouterr().out
    assert "LFDKIT_DISABLE_PLUGINS" not in os.environ


EVAL_SRC = '''
"""A third-party metric and evaluation protocol."""
import numpy as np
from pydantic import BaseModel, ConfigDict

from lfdkit.plugin import DataError, Metric, Protocol, hookimpl


class MaxAbsError(Metric):
    """The largest absolute error over all test samples and outputs."""
    name = "max_abs_error"
    unit = "{u}"

    def score(self, y_true, prediction):
        return float(np.max(np.abs(np.asarray(y_true) - np.asarray(prediction.mean))))


class FirstOutOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    which: int = 0


class FirstOut(Protocol):
    """Fit on every demonstration but one (``options.which``, default the first) and score on it."""
    name = "first_out"
    uses = frozenset({"metrics"})
    options = FirstOutOptions

    def run(self, context):
        from lfdkit.evaluation import protocol_options, score

        which = protocol_options(context).which
        data = context.raw
        if not 0 <= which < len(data):
            raise DataError(f"evaluate.options.which: {which} is not a demonstration index")
        held = data.names[which]
        train, test = data.split([held])
        policy = context.fit_policy(train)
        X, Y = context.test_design(test, None, policy)
        pred = policy.predict(X)
        for name in context.task.evaluate.metrics:
            context.metrics[name] = score(name, Y, pred)
        context.details["first_out"] = {"test": held}


@hookimpl
def lfdkit_register_metrics():
    return [MaxAbsError()]


@hookimpl
def lfdkit_register_protocols():
    return [FirstOut()]
'''


@pytest.fixture(scope="module")
def eval_plugin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return pip_install(tmp_path_factory.mktemp("evalx"), "lfdkit_evalx", EVAL_SRC,
                       _pyproject("lfdkit-evalx", "0.2.0", "evalx", "lfdkit_evalx"))


def test_third_party_metric_and_protocol_are_used_from_a_task_file(eval_plugin: Path, task_file: Path,
                                                                   tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace(
        "protocol: leave_one_out\n  metrics: [rmse, r2, nlpd, coverage95]",
        "protocol: first_out\n  metrics: [rmse, max_abs_error]\n  options: {which: 1}"))
    listing = run_cli("plugins", site=eval_plugin).stdout.splitlines()
    assert ["protocol", "first_out", "lfdkit-evalx", "0.2.0"] in [r.split()[:4] for r in listing]
    assert ["metric", "max_abs_error", "lfdkit-evalx", "0.2.0"] in [r.split()[:4] for r in listing]
    out = tmp_path / "out"
    res = run_cli("run", str(task_file), "--out", str(out), "--quiet", site=eval_plugin)
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["details"]["first_out"] == {"test": "d1"}
    metrics = report["metrics"]
    assert metrics["max_abs_error"] >= metrics["rmse"] > 0  # the max of |error| bounds its RMS


def test_third_party_protocol_settings_are_validated(eval_plugin: Path, task_file: Path) -> None:
    text = task_file.read_text().replace("protocol: leave_one_out", "protocol: first_out")
    task_file.write_text(text.replace("metrics: [rmse", "test_fraction: 0.3\n  options: {whch: 1}\n  metrics: [rmse"))
    res = run_cli("validate", str(task_file), site=eval_plugin)
    assert res.returncode == 1
    assert "protocol 'first_out' does not use 'test_fraction'" in res.stdout
    assert "protocol 'first_out' has no option 'whch' (its options: which)" in res.stdout
    task_file.write_text(text.replace("metrics: [rmse, r2", "metrics: [rmse, max_abs_eror"))
    res = run_cli("validate", str(task_file), site=eval_plugin)
    assert "unknown metric 'max_abs_eror'" in res.stdout and "max_abs_error" in res.stdout
    assert run_cli("validate", str(task_file), site=[]).stdout.count("unknown protocol 'first_out'") == 1
