"""Run folders (lfdkit.runfolder): lfdkit deletes or replaces only what it provably wrote, never
writes through a symbolic link, runs one at a time per folder, and leaves report.json only after a
successful run (issue 12, cases 1, 3, 4, 5, 7, 9)."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit import pipeline
from lfdkit.errors import LfdkitError
from lfdkit.runfolder import LOCK_FILE, RUN_MARKER, TMP_PREFIX, RunFolder, replacing_file
from tests.core.test_cli import assert_user_error
from tests.core.test_plugins import lfdkit_cli


def tree(folder: Path) -> dict[str, bytes | str]:
    """Every path under ``folder`` (not following links): file bytes, 'dir' or 'link -> target'."""
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = f"link -> {os.readlink(p)}"
        elif p.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = p.read_bytes()
    return out


def marker(out: Path) -> dict:
    return json.loads((out / RUN_MARKER).read_text())


def assert_clean(out: Path) -> None:
    """No temporary names and no lock left behind."""
    names = os.listdir(out)
    assert LOCK_FILE not in names and not [n for n in names if n.startswith(TMP_PREFIX)], names


@pytest.fixture
def run_folder(task_file: Path, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    lfdkit.run(task_file, out=out)
    return out


# -- case 1: a foreign report.json is no marker; foreign folders are refused --------------------

def test_foreign_report_naming_user_files_deletes_nothing(task_file: Path, tmp_path: Path) -> None:
    proj = tmp_path / "proj"
    (proj / "src").mkdir(parents=True)
    (proj / "src" / "main.py").write_text("print('mine')\n")
    (proj / "README").write_text("my project\n")
    (proj / "report.json").write_text(json.dumps({"task": "mine", "artifacts": ["src/", "README"]}))
    before = tree(proj)
    res = lfdkit_cli("run", str(task_file), "--out", str(proj), "--quiet")
    assert_user_error(res, f"--out {proj}: the folder holds files that are not an lfdkit run", "--allow-existing")
    assert tree(proj) == before
    # allowed in: the foreign report.json is still not replaced, nothing is deleted
    with pytest.raises(LfdkitError, match=r"report.json \(a file\) exists and lfdkit did not write it"):
        lfdkit.run(task_file, out=proj, allow_existing=True)
    assert tree(proj) == before


def test_allow_existing_writes_beside_foreign_files_and_never_deletes_them(task_file: Path,
                                                                           tmp_path: Path) -> None:
    proj = tmp_path / "proj"
    (proj / "src").mkdir(parents=True)
    (proj / "src" / "main.py").write_text("print('mine')\n")
    (proj / "README").write_text("my project\n")
    before = tree(proj)
    res = lfdkit_cli("run", str(task_file), "--out", str(proj), "--quiet", "--allow-existing")
    assert res.returncode == 0, res.stderr
    for _ in range(2):  # now a run folder: reused without the flag; the user's files stay
        lfdkit.run(task_file, out=proj)
        after = tree(proj)
        assert {k: v for k, v in after.items() if k in before} == before
        assert set(after) - set(before) >= {RUN_MARKER, "report.json", "policy", "policy/arrays.npz"}
        assert_clean(proj)
    recorded = set(marker(proj)["files"])
    assert recorded == {"report.json", "report.html", "policy/policy.json", "policy/arrays.npz",
                        "policy/inputs.json"}


def test_changed_outputs_are_kept_and_never_replaced(run_folder: Path, task_file: Path) -> None:
    arrays = run_folder / "policy" / "arrays.npz"
    arrays.write_bytes(arrays.read_bytes() + b"my edit")
    (run_folder / "report.json").write_text('{"mine": true}')
    kept = tree(run_folder)
    with pytest.raises(LfdkitError, match=r"report.json \(a file\) exists and lfdkit did not write it "
                                          r"\(or it was changed since\)"):
        lfdkit.run(task_file, out=run_folder)
    assert {k: v for k, v in tree(run_folder).items() if k != RUN_MARKER} == \
        {k: v for k, v in kept.items() if k != RUN_MARKER}
    (run_folder / "report.json").unlink()
    with pytest.raises(LfdkitError, match=r"policy/ \(a folder\) exists and lfdkit did not write it"):
        lfdkit.run(task_file, out=run_folder)
    assert arrays.read_bytes().endswith(b"my edit")  # the other policy files were lfdkit's: removed
    assert sorted(os.listdir(run_folder / "policy")) == ["arrays.npz"]


def test_forged_or_old_markers_record_nothing(task_file: Path, tmp_path: Path) -> None:
    """A marker without lfdkit's records (an older lfdkit's, or one listing the user's files) makes
    the folder reusable but deletes nothing; a marker that is not lfdkit's at all is refused."""
    out = tmp_path / "out"
    (out / "data").mkdir(parents=True)
    (out / "data" / "x.csv").write_text("1,2\n")
    (out / RUN_MARKER).write_text(json.dumps({"artifacts": ["data/", "../x", "/etc/hostname"]}))
    lfdkit.run(task_file, out=out)
    assert (out / "data" / "x.csv").read_text() == "1,2\n"
    (out / RUN_MARKER).write_text("[1, 2]")
    with pytest.raises(LfdkitError, match=r"\.lfdkit-run\.json is not an lfdkit marker"):
        lfdkit.run(task_file, out=out)


# -- case 3: writes never follow symbolic links ---------------------------------------------------

@pytest.mark.parametrize("name", ["report.json", RUN_MARKER, "policy"])
def test_symlinks_in_the_run_folder_are_never_followed(run_folder: Path, task_file: Path, tmp_path: Path,
                                                       name: str) -> None:
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "file").write_text("VICTIM")
    (victim / "policy.json").write_text("VICTIM")
    target = victim if name == "policy" else victim / "file"
    path = run_folder / name
    if path.is_dir():
        for p in sorted(path.iterdir()):
            p.unlink()
        path.rmdir()
    else:
        path.unlink()
    path.symlink_to(target)
    before = tree(victim)
    res = lfdkit_cli("run", str(task_file), "--out", str(run_folder), "--quiet")
    assert_user_error(res, f"--out {run_folder}: {name}", "symbolic link")
    assert tree(victim) == before and path.is_symlink()
    assert len((res.stdout + res.stderr).strip().splitlines()) == 1


def test_replacing_file_replaces_a_link_not_its_target(tmp_path: Path) -> None:
    """persist.write_policy and write_input_schema write this way: a link at the name is
    replaced, the file it points to is untouched; a failed write leaves the old file."""
    target = tmp_path / "outside.txt"
    target.write_text("keep")
    link = tmp_path / "d" / "arrays.npz"
    link.parent.mkdir()
    link.symlink_to(target)
    with replacing_file(link) as f:
        f.write(b"new")
    assert target.read_text() == "keep" and not link.is_symlink() and link.read_bytes() == b"new"
    with pytest.raises(RuntimeError), replacing_file(link) as f:
        f.write(b"half")
        raise RuntimeError("writer failed")
    assert link.read_bytes() == b"new" and os.listdir(link.parent) == ["arrays.npz"]


def test_saving_a_policy_over_symlinks_leaves_their_targets(run_folder: Path, tmp_path: Path) -> None:
    from lfdkit.persist import save_policy

    policy = lfdkit.load_policy(run_folder / "policy")
    target = tmp_path / "outside.npz"
    target.write_bytes(b"keep")
    d = tmp_path / "saved"
    d.mkdir()
    for name in ("arrays.npz", "policy.json", "inputs.json"):
        (d / name).symlink_to(target)
    save_policy(policy, d)
    assert target.read_bytes() == b"keep"
    assert not any((d / n).is_symlink() for n in os.listdir(d))
    np.testing.assert_allclose(lfdkit.load_policy(d).predict(np.array([[0.3]])).mean,
                               policy.predict(np.array([[0.3]])).mean)


# -- case 4: one run at a time --------------------------------------------------------------------

def test_second_run_is_refused_while_the_folder_is_locked(run_folder: Path, task_file: Path) -> None:
    before = tree(run_folder)
    holder = RunFolder(run_folder, "taskA")
    holder.begin()  # what a run does first: lock, remove report.json
    try:
        assert not (run_folder / "report.json").exists()
        with pytest.raises(LfdkitError, match=rf"another lfdkit run is writing into this folder "
                                              rf"\(pid {os.getpid()}, task 'taskA', started "):
            lfdkit.run(task_file, out=run_folder)
        assert marker(run_folder)["task"] == "taskA" and marker(run_folder)["state"] == "running"
    finally:
        holder.close("failed", "stopped by the test")
    assert not (run_folder / LOCK_FILE).exists()
    assert set(tree(run_folder)) == set(before) - {"report.json"}
    lfdkit.run(task_file, out=run_folder)


def test_lock_held_by_another_process_names_it(run_folder: Path, task_file: Path) -> None:
    code = ("import sys, time; from lfdkit.runfolder import RunFolder; f = RunFolder(sys.argv[1], 'taskA'); "
            "f.begin(); print('locked', flush=True); time.sleep(120)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(run_folder)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        res = lfdkit_cli("run", str(task_file), "--out", str(run_folder), "--quiet")
        assert_user_error(res, f"another lfdkit run is writing into this folder (pid {holder.pid}, task 'taskA'")
    finally:
        holder.kill()
        holder.wait()
    # the holder died without cleaning up: its lock is stale and taken over
    assert (run_folder / LOCK_FILE).exists()
    report = lfdkit.run(task_file, out=run_folder)
    assert report["task"] == "tiny" and not (run_folder / LOCK_FILE).exists()


# -- case 5: report.json only after a successful run ----------------------------------------------

def test_data_error_in_a_rerun_removes_the_old_report(run_folder: Path, task_file: Path, demo_dir: Path) -> None:
    bad = dict(np.load(demo_dir / "d2.npz"))
    bad["y"][17] = np.nan
    np.savez(demo_dir / "d2.npz", **bad)
    with pytest.raises(LfdkitError, match="non-finite"):
        lfdkit.run(task_file, out=run_folder)
    assert not (run_folder / "report.json").exists()
    m = marker(run_folder)
    assert m["state"] == "failed" and "non-finite" in m["error"]
    assert_clean(run_folder)


def test_a_rerun_whose_task_file_is_invalid_removes_the_old_report(run_folder: Path, task_file: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """The folder is claimed before the task file is validated (lfdkit.cli._claim_previous_run):
    an invalid rerun leaves no report.json that looks current, and the marker says why."""
    from lfdkit.cli import main

    task_file.write_text(task_file.read_text().replace("noise: 0.01", "noise: -1"))
    assert main(["run", str(task_file), "--out", str(run_folder)]) == 2
    assert "policy.noise" in capsys.readouterr().err
    assert not (run_folder / "report.json").exists()
    m = marker(run_folder)
    assert m["state"] == "failed" and "policy.noise" in m["error"]
    assert_clean(run_folder)
    # a valid rerun afterwards takes the folder over as usual
    task_file.write_text(task_file.read_text().replace("noise: -1", "noise: 0.01"))
    assert main(["run", str(task_file), "--out", str(run_folder), "--quiet"]) == 0
    assert (run_folder / "report.json").is_file() and marker(run_folder)["state"] == "succeeded"


@pytest.mark.parametrize("stage", ["_learn", "_evaluate", "_report"])
def test_interrupted_rerun_leaves_no_report_and_no_half_written_output(run_folder: Path, task_file: Path,
                                                                       monkeypatch, stage: str) -> None:
    original = getattr(pipeline, stage)

    def interrupted(ctx):
        if stage == "_learn":  # in the middle of writing policy/
            with ctx.output_dir("policy") as path:
                (path / "policy.json").write_text("{half")
                raise KeyboardInterrupt
        original(ctx)
        raise KeyboardInterrupt

    def half_report(self, data: bytes) -> None:  # in the middle of writing report.json
        with self._output("report.json", is_dir=False, artifact=False, succeeded=True) as path:
            path.write_bytes(data[: len(data) // 2])
            raise KeyboardInterrupt

    if stage == "_report":
        monkeypatch.setattr(RunFolder, "write_report", half_report)
    else:
        monkeypatch.setattr(pipeline, stage, interrupted)
    with pytest.raises(KeyboardInterrupt):
        lfdkit.run(task_file, out=run_folder)
    assert not (run_folder / "report.json").exists()
    assert marker(run_folder)["state"] == "interrupted"
    assert_clean(run_folder)
    if (run_folder / "policy").exists():
        lfdkit.load_policy(run_folder / "policy")  # complete, or not there at all
    else:
        assert stage == "_learn"
    monkeypatch.undo()
    lfdkit.run(task_file, out=run_folder)  # and the folder is reused
    assert sorted(os.listdir(run_folder)) == [RUN_MARKER, "policy", "report.html", "report.json"]


def test_leftovers_of_a_killed_run_are_removed(run_folder: Path, task_file: Path) -> None:
    """A run killed outright (SIGKILL) leaves its temporary names listed as pending: the next run
    removes them; a temporary-looking name the marker does not list is the user's and stays."""
    m = marker(run_folder)
    tmp = run_folder / f"{TMP_PREFIX}99-1-policy"
    tmp.mkdir()
    (tmp / "arrays.npz").write_bytes(b"half")
    m["pending"] = [tmp.name]
    (run_folder / RUN_MARKER).write_text(json.dumps(m))
    (run_folder / f"{TMP_PREFIX}mine").write_text("not lfdkit's")
    lfdkit.run(task_file, out=run_folder)
    assert not tmp.exists() and (run_folder / f"{TMP_PREFIX}mine").read_text() == "not lfdkit's"


# -- case 7: OS errors and names taken by the wrong kind of file ----------------------------------

def test_a_file_named_policy_is_refused_and_kept(run_folder: Path, task_file: Path) -> None:
    for p in (run_folder / "policy").iterdir():
        p.unlink()
    (run_folder / "policy").rmdir()
    (run_folder / "policy").write_text("my file")
    res = lfdkit_cli("run", str(task_file), "--out", str(run_folder), "--quiet")
    assert_user_error(res, f"--out {run_folder}: policy/ (a file) exists and lfdkit did not write it")
    assert (run_folder / "policy").read_text() == "my file"


def test_a_folder_named_like_a_plot_is_refused(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("plots: false", "plots: true"))
    out = tmp_path / "out"
    (out / "policy.png").mkdir(parents=True)
    (out / "policy.png" / "mine.txt").write_text("keep")
    res = lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet", "--allow-existing")
    assert_user_error(res, f"--out {out}: policy.png (a folder) exists and lfdkit did not write it")
    assert (out / "policy.png" / "mine.txt").read_text() == "keep"
    assert not (out / "report.json").exists() and marker(out)["state"] == "failed"
    assert_clean(out)


def test_disk_full_is_one_line_naming_the_path(task_file: Path, tmp_path: Path) -> None:
    """RLIMIT_FSIZE makes every write past 4 KiB fail with EFBIG, as a full disk fails with ENOSPC."""
    out = tmp_path / "out"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    res = subprocess.run([sys.executable, "-m", "lfdkit", "run", str(task_file), "--out", str(out), "--quiet"],
                         capture_output=True, text=True, preexec_fn=limit, timeout=600)
    assert_user_error(res, f"--out {out}: cannot write policy/: {out / 'policy'}/arrays.npz: File too large")
    assert len(res.stderr.strip().splitlines()) == 1
    assert sorted(os.listdir(out)) == [RUN_MARKER] and marker(out)["state"] == "failed"


def test_any_os_error_is_one_line(monkeypatch, capsys) -> None:
    from lfdkit import cli

    def broken(args):
        raise IsADirectoryError(21, "Is a directory", "somewhere/policy.png")

    monkeypatch.setitem(cli.COMMANDS, "schema", broken)
    assert cli.main(["schema"]) == 2
    assert capsys.readouterr().err == "lfdkit: error: somewhere/policy.png: Is a directory\n"


# -- case 9: SIGINT and SIGTERM at any moment -----------------------------------------------------

def _interrupt(args: list[str], signum: int, after: float, wait_for: Path | None, cwd: Path) -> tuple[int, str]:
    """Start ``lfdkit ARGS`` (as the console script does, through ``-c`` so that the start of
    lfdkit's code is known: 'ready' on stderr comes once the interpreter has started and the
    ``lfdkit`` package's first lines ran, before the CLI, numpy, torch ... are imported), wait for
    ``wait_for`` to exist if given, sleep ``after`` seconds and send ``signum``."""
    code = ("import sys; sys.argv = ['lfdkit', *sys.argv[1:]]; import lfdkit, runpy; sys.stderr.write('ready\\n'); "
            "sys.stderr.flush(); runpy.run_module('lfdkit', run_name='__main__')")
    p = subprocess.Popen([sys.executable, "-c", code, *args], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True, cwd=cwd)
    assert p.stderr.readline() == "ready\n"
    t0 = time.monotonic()
    while wait_for is not None and not wait_for.exists() and p.poll() is None and time.monotonic() - t0 < 300:
        time.sleep(0.002)
    time.sleep(after)
    p.send_signal(signum)
    out, err = p.communicate(timeout=300)
    return p.returncode, out + err


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signals_during_imports_give_interrupted(task_file: Path, tmp_path: Path, signum: int) -> None:
    for after in (0.0, 0.01, 0.03, 0.1, 0.3, 0.6):
        rc, text = _interrupt(["run", "task.yaml", "--out", "o", "--quiet"], signum, after, None, tmp_path)
        if rc == 0:  # the whole run fitted in the delay: nothing to interrupt
            continue
        assert (rc, text.strip().splitlines()[-1:]) == (130, ["lfdkit: interrupted"]), text
        assert "Traceback" not in text and "Error" not in text, text
        assert not (tmp_path / "o" / "report.json").exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signals_during_a_rerun_leave_a_clear_folder(task_file: Path, tmp_path: Path, signum: int) -> None:
    task_file.write_text(task_file.read_text().replace("plots: false", "plots: true"))
    out = tmp_path / "o"
    lfdkit.run(task_file, out=out)
    for after in (0.0, 0.05, 0.3, 1.0):
        rc, text = _interrupt(["run", "task.yaml", "--out", "o", "--quiet"], signum, after, out / LOCK_FILE,
                              tmp_path)
        if rc == 0:
            assert marker(out)["state"] == "succeeded" and (out / "report.json").exists()
            continue
        assert (rc, text.strip().splitlines()[-1:]) == (130, ["lfdkit: interrupted"]), text
        assert "Traceback" not in text, text
        assert not (out / "report.json").exists() and marker(out)["state"] == "interrupted"
        assert_clean(out)
        if (out / "policy").exists():
            lfdkit.load_policy(out / "policy")
        for png in out.glob("*.png"):
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lfdkit.run(task_file, out=out)
    assert (out / "report.json").exists() and marker(out)["state"] == "succeeded"


def test_files_a_backend_writes_itself_are_recorded_and_removed_next_time(task_file: Path, tmp_path: Path,
                                                                          monkeypatch) -> None:
    """A backend (e.g. pybullet_tiago's frames) writes into ``out_dir`` itself and appends the names
    to ``ctx.artifacts``: recorded when the run ends, so the next run removes them; a name that was
    there before the run is never recorded as lfdkit's."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.png").write_bytes(b"user's")

    def execute(ctx):
        (ctx.out_dir / "frame_0.png").write_bytes(b"frame")
        ctx.artifacts.extend(["frame_0.png", "mine.png", "../escape.png"])

    monkeypatch.setattr(pipeline, "_execute", execute)
    report = lfdkit.run(task_file, out=out, allow_existing=True)
    assert "frame_0.png" in report["artifacts"]
    files = marker(out)["files"]
    assert "frame_0.png" in files and "mine.png" not in files
    monkeypatch.undo()
    lfdkit.run(task_file, out=out)
    assert not (out / "frame_0.png").exists() and (out / "mine.png").read_bytes() == b"user's"
