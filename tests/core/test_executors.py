"""Executors (lfdkit.executors): local processes and Ray give the serial run's results."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lfdkit import executors
from lfdkit.cli import main
from lfdkit.errors import DataError, LfdkitError, SpecError

TASK = """\
name: parallel
seed: 3
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs:
  - {name: phase}
outputs: [y, z]
align: {type: dtw, reference: medoid, n_samples: 15}
policy: {type: gp, kernel: {type: se, lengthscale: 0.3}, noise: 0.01, optimize: true, restarts: 1, maxiter: 30}
evaluate:
  protocol: leave_one_out
  metrics: [rmse, nlpd, coverage95]
  variants:
    rough: {policy: {type: gp, kernel: {type: matern, nu: 1.5, lengthscale: 0.1}, noise: 0.01, optimize: false}}
  splits:
    early_late: {train: {k: [0, 1, 2]}, test: {k: [3, 4]}}
report: {plots: false}
"""


def _write_demos(folder: Path) -> None:
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    folder.mkdir()
    rng = np.random.default_rng(7)
    for k in range(5):
        v = np.linspace(0.0, 1.0, 30)
        u = v ** (1.0 + 0.15 * k)  # warped in time: the alignment has work to do
        channels = {"y": np.sin(2 * np.pi * u) + 0.02 * rng.standard_normal(30), "z": 2.0 * u}
        write_npz(Demonstration(name=f"d{k}", t=v * (1.0 + 0.2 * k), channels=channels, attrs={"k": k}),
                  folder / f"d{k}.npz")


@pytest.fixture
def parallel_task(tmp_path: Path) -> Path:
    _write_demos(tmp_path / "demos")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def _untimed(value):
    """``value`` without its wall-clock times (``fit_time_s``, ...): they differ between any two runs."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if not k.endswith("time_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _report(task: Path, out: Path, *options: str) -> dict:
    assert main(["run", str(task), "--out", str(out), "--quiet", *options]) == 0
    return json.loads((out / "report.json").read_text())


# --- module-level job functions (workers import this module by name) -----------------------------

def _slow_square(x: int) -> int:
    time.sleep(0.05 * (4 - x))  # the first jobs finish last
    return x * x


def _threads(_: int) -> dict:
    import torch
    from threadpoolctl import threadpool_info

    import scipy.linalg  # noqa: F401

    return {"torch": torch.get_num_threads(), "blas": sorted({p["num_threads"] for p in threadpool_info()}),
            "pid": os.getpid()}


def _open_paths(_: int) -> list[str]:
    paths = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            paths.append(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return paths


def _fail(kind: str) -> None:
    if kind == "spec":
        raise SpecError(["a.b: first problem", "c: second problem"])
    if kind == "data":
        raise DataError("demonstration 'd1' is empty")
    raise ValueError("plain bug")


# --- tests ------------------------------------------------------------------------------------------

def test_job_seeds_depend_on_the_seed_and_position_only() -> None:
    seeds = [executors.job_seed(3, i) for i in range(6)]
    assert seeds == [executors.job_seed(3, i) for i in range(6)]  # no hidden state
    assert len(set(seeds)) == 6 and all(0 <= s < 2**63 for s in seeds)
    assert executors.job_seed(4, 0) != seeds[0]
    assert list(reversed(seeds)) == [executors.job_seed(3, i) for i in reversed(range(6))]


def test_process_executor_keeps_the_order_of_the_jobs_and_runs_one_thread_per_worker() -> None:
    assert executors.start_method() == "fork"  # Linux, torch on one thread (conftest): forked workers
    ex = executors.ProcessExecutor(2)
    try:
        ex.start()
        assert list(ex.map(_slow_square, [0, 1, 2, 3])) == [0, 1, 4, 9]
        info = list(ex.map(_threads, [0, 1, 2, 3]))
    finally:
        ex.close()
    assert {i["torch"] for i in info} == {1}
    assert {n for i in info for n in i["blas"]} == {1}
    assert os.getpid() not in {i["pid"] for i in info} and len({i["pid"] for i in info}) <= 2


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc")
def test_a_forked_worker_does_not_hold_the_run_folder_lock(tmp_path: Path) -> None:
    from lfdkit.runfolder import LOCK_FILE, RunFolder

    folder = RunFolder(tmp_path / "out", task="t")
    with folder.session():
        folder.prepare()  # locked by this process
        ex = executors.ProcessExecutor(2)
        try:
            seen = list(ex.map(_open_paths, [0, 1]))
        finally:
            ex.close()
        assert str(tmp_path / "out" / LOCK_FILE) in _open_paths(0)  # the parent still holds it
    assert not [p for paths in seen for p in paths if str(tmp_path / "out") in p]


@pytest.mark.slow  # starts a forkserver (imports torch once more)
def test_workers_run_one_thread_when_the_main_process_runs_more() -> None:
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert executors.start_method() == "forkserver"  # not fork of a process with a torch pool
        ex = executors.ProcessExecutor(2)
        try:
            info = list(ex.map(_threads, [0, 1]))
        finally:
            ex.close()
    finally:
        torch.set_num_threads(before)
    assert {i["torch"] for i in info} == {1}
    assert {n for i in info for n in i["blas"]} == {1}


def test_start_method_can_be_chosen_and_a_bad_one_is_one_line(monkeypatch) -> None:
    monkeypatch.setenv("LFDKIT_START_METHOD", "spawn")
    assert executors.start_method() == "spawn"
    monkeypatch.setenv("LFDKIT_START_METHOD", "thread")
    with pytest.raises(LfdkitError, match="LFDKIT_START_METHOD: expected one of .*got 'thread'"):
        executors.start_method()


@pytest.mark.parametrize("kind, cls, text", [("spec", SpecError, "a.b: first problem\nc: second problem"),
                                             ("data", DataError, "demonstration 'd1' is empty"),
                                             ("bug", ValueError, "plain bug")])
def test_a_failing_job_comes_back_as_its_own_error_class_and_message(kind, cls, text) -> None:
    import pickle

    failure = pickle.loads(pickle.dumps(executors.run_job(_fail, kind)))  # as it crosses from a worker
    error = failure.error()
    assert type(error) is cls and str(error) == text
    if kind == "spec":  # a SpecError pickled as is would come back with one problem per character
        assert error.problems == ["a.b: first problem", "c: second problem"]
    assert any("in a worker" in note and "_fail" in note for note in error.__notes__)  # for --debug


def test_a_failing_job_in_a_worker_process_raises_in_the_caller() -> None:
    ex = executors.ProcessExecutor(2)
    try:
        with pytest.raises(SpecError) as info:
            list(ex.map(_fail, ["spec", "data"]))
    finally:
        ex.close()
    assert info.value.problems == ["a.b: first problem", "c: second problem"]


def test_make_executor_checks_its_options() -> None:
    assert isinstance(executors.make_executor(1), executors.SerialExecutor)
    assert isinstance(executors.make_executor(None), executors.SerialExecutor)
    assert executors.make_executor(3).workers == 3
    with pytest.raises(LfdkitError, match="--jobs: expected a whole number >= 1"):
        executors.make_executor(0)
    with pytest.raises(LfdkitError, match="--ray-address: only used with --executor ray"):
        executors.make_executor(2, "local", "127.0.0.1:6379")
    with pytest.raises(LfdkitError, match="--executor: expected one of local, ray"):
        executors.make_executor(2, "dask")


def test_jobs_option_refuses_zero_in_one_line(parallel_task: Path, tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", str(parallel_task), "--jobs", "0"])
    assert info.value.code == 2
    assert "argument --jobs/-j: expected a whole number >= 1, got '0'" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow  # end-to-end runs
def test_jobs_2_gives_the_serial_report(parallel_task: Path, tmp_path: Path) -> None:
    serial = _report(parallel_task, tmp_path / "serial")
    parallel = _report(parallel_task, tmp_path / "jobs2", "--jobs", "2")
    # folds (with their DTW alignments), the variant and the named split: identical to the bit
    assert parallel["metrics"] == serial["metrics"]
    assert _untimed(parallel["details"]) == _untimed(serial["details"])
    assert {"rough.rmse", "early_late.rmse", "rough.early_late.nlpd", "rmse_per_fold"} <= set(serial["metrics"])
    assert len(serial["details"]["folds"]["main"]) == 5


def test_ray_missing_is_one_line_with_the_install_hint(parallel_task: Path, tmp_path: Path, monkeypatch,
                                                       capsys) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    code = main(["run", str(parallel_task), "--out", str(tmp_path / "out"), "--quiet", "--executor", "ray"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1] == ("lfdkit: error: --executor ray: Ray is not installed; install it with "
                       "pip install 'lfdkit[ray]'")
    assert not (tmp_path / "out" / "report.json").exists()


@pytest.fixture(scope="module")
def ray_cluster():
    """One local 2-CPU Ray cluster for the Ray tests of this module (a start costs seconds)."""
    ray = pytest.importorskip("ray")
    here = str(Path(__file__).parent)  # Ray's workers import this module's job functions by name
    path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield ray
    ray.shutdown()


@pytest.mark.slow  # end-to-end runs
def test_ray_executor_keeps_the_order_and_the_errors(ray_cluster) -> None:
    ex = executors.RayExecutor(2)
    assert list(ex.map(_slow_square, [0, 1, 2, 3])) == [0, 1, 4, 9]
    assert {i["torch"] for i in ex.map(_threads, [0, 1])} == {1}
    with pytest.raises(SpecError) as info:
        list(ex.map(_fail, ["spec"]))
    assert info.value.problems == ["a.b: first problem", "c: second problem"]
    ex.close()
    assert ray_cluster.is_initialized()  # a session this executor did not start is left running


@pytest.mark.slow  # end-to-end runs
def test_ray_run_gives_the_serial_report(ray_cluster, parallel_task: Path, tmp_path: Path) -> None:
    serial = _report(parallel_task, tmp_path / "serial")
    on_ray = _report(parallel_task, tmp_path / "ray", "--executor", "ray")
    assert on_ray["metrics"] == serial["metrics"]
    assert _untimed(on_ray["details"]) == _untimed(serial["details"])
