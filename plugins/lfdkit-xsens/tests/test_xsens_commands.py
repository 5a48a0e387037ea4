"""``lfdkit xsens generate | replay | record`` through the real CLI (lfdkit_xsens.commands)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import numpy as np

from lfdkit_xsens.commands import load_motion


def _lfdkit(*args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "lfdkit", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120, **kw)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_generate_replay_record_end_to_end(tmp_path):
    r = _lfdkit("xsens", "generate", "spiral", "--out", "s.mvnx", "--duration", "2", "--rate", "30", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "wrote s.mvnx (61 frames" in r.stdout
    port = _free_port()
    rec = subprocess.Popen([sys.executable, "-m", "lfdkit", "xsens", "record", "--port", str(port), "--seconds",
                            "60", "--idle-stop", "2", "--out", "rec.npz"], cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while "listening" not in (line := rec.stdout.readline()):
            assert line, rec.stderr.read()
        r = _lfdkit("xsens", "replay", "s.mvnx", "--port", str(port), "--speed", "5", "--items-per-datagram", "10",
                    "--faults", "drop=0.1,garbage=0.1", "--seed", "3", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        out, err = rec.communicate(timeout=60)
    finally:
        rec.kill()
    assert rec.returncode == 0, err
    assert "kept " in out and "lost samples" in out and "malformed" in out
    kept = int(out.split("kept ")[1].split()[0])
    rec_motion, orig = load_motion(tmp_path / "rec.npz"), load_motion(tmp_path / "s.mvnx")
    assert rec_motion.t.size == kept and 30 < kept < 61
    assert np.allclose(rec_motion.positions[0], orig.positions[0], atol=1e-6)


def test_user_errors_are_one_line_and_nothing_is_overwritten(tmp_path):
    (tmp_path / "s.mvnx").write_text("mine")
    r = _lfdkit("xsens", "generate", "walk", "--out", "s.mvnx", cwd=tmp_path)
    assert r.returncode == 2 and "exists; not overwriting" in r.stderr and "Traceback" not in r.stderr
    assert (tmp_path / "s.mvnx").read_text() == "mine"
    r = _lfdkit("xsens", "replay", "s.mvnx", "--port", "9", cwd=tmp_path)
    assert r.returncode == 2 and "s.mvnx" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = _lfdkit("xsens", "record", "--seconds", "1", "--out", "s.mvnx", cwd=tmp_path)
    assert r.returncode == 2 and "exists" in r.stderr
    r = _lfdkit("xsens", "record", "--seconds", "0.3", "--port", str(_free_port()), "--out", "x.npz", cwd=tmp_path)
    assert r.returncode == 2 and "0 complete sample(s)" in r.stderr and not (tmp_path / "x.npz").exists()
    r = _lfdkit("xsens", "replay", "s.mvnx", "--faults", "explode=1", cwd=tmp_path)
    assert r.returncode == 2 and "unknown fault" in r.stderr
