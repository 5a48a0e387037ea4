"""Bounded reading of untrusted files: regular files only, size, depth, no echo (lfdkit.safeio)."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from lfdkit.errors import DataError
from lfdkit.safeio import MAX_JSON_DEPTH, json_depth, loads_json, read_bytes, read_json, read_text


def no_hang(fn, seconds: float = 10.0):
    """Run ``fn`` in a daemon thread; its exception (or None), failing if it is still running."""
    box: dict = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still reading after {seconds} s"
    return box.get("error")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifo_is_refused_without_waiting_for_a_writer(tmp_path: Path) -> None:
    fifo = tmp_path / "policy.json"
    os.mkfifo(fifo)
    exc = no_hang(lambda: read_json(fifo, "a policy.json"))
    assert isinstance(exc, DataError)
    assert str(exc) == f"{fifo}: is a FIFO (named pipe); expected a policy.json (a regular file)"


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_dev_zero_is_refused() -> None:
    exc = no_hang(lambda: read_bytes("/dev/zero", 1000, "a JSON sidecar"))
    assert isinstance(exc, DataError) and str(exc) == "/dev/zero: is a device; expected a JSON sidecar (a regular file)"


def test_folder_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r": is a folder; expected a JSON file \(a regular file\)$"):
        read_json(tmp_path, "a JSON file")
    with pytest.raises(FileNotFoundError):
        read_json(tmp_path / "none.json")


def test_size_limit_and_symlinks_to_regular_files(tmp_path: Path) -> None:
    big = tmp_path / "big.json"
    big.write_text("[" + "0," * 600 + "0]")
    with pytest.raises(DataError, match=r"big\.json: 1203 bytes is too large for a sidecar \(at most 1000\)"):
        read_json(big, "a sidecar", max_bytes=1000)
    link = tmp_path / "link.json"
    link.symlink_to(big)
    assert len(read_json(link)) == 601


def test_not_utf8_is_located(tmp_path: Path) -> None:
    p = tmp_path / "latin1.json"
    p.write_bytes(b'{"name":\n  "caf\xe9"}')
    with pytest.raises(DataError, match=r"latin1\.json:2:7: byte 0xe9 is not UTF-8; a sidecar must be UTF-8 text"):
        read_text(p, 1000, "a sidecar")
    bom = tmp_path / "bom.json"
    bom.write_bytes(b'\xef\xbb\xbf{"a": 1}')
    assert read_json(bom) == {"a": 1}


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 5000, 200_000])
def test_deep_json_is_one_error_not_recursion(depth: int) -> None:
    text = '{"a": ' + "[" * (depth - 1) + "]" * (depth - 1) + "}"
    with pytest.raises(DataError, match=rf"^x\.json:1:{MAX_JSON_DEPTH + 6}: nested deeper than "
                                        rf"{MAX_JSON_DEPTH} levels; expected a sidecar$"):
        loads_json(text, "x.json", "a sidecar")


def test_depth_limit_is_inclusive_and_ignores_strings() -> None:
    ok = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    assert json_depth(ok) == (MAX_JSON_DEPTH, -1)
    assert loads_json(ok, "x") == json.loads(ok)
    assert loads_json('{"s": "[[[[[[[[\\"[[[[{{{{"}', "x", max_depth=1) == {"s": '[[[[[[[["[[[[{{{{'}


def test_huge_integer_and_invalid_json_are_located() -> None:
    with pytest.raises(DataError, match=r"^x\.json:2:3: an integer of more than 400 digits; expected"):
        loads_json('{"a":\n  ' + "9" * 5000 + "}", "x.json")
    with pytest.raises(DataError, match=r"^x\.json:1:2: invalid JSON \(Expecting property name"):
        loads_json("{oops", "x.json")


def test_content_is_never_echoed(tmp_path: Path) -> None:
    secret = tmp_path / "shadow"
    secret.write_text("root:$6$SECRETHASH:19000:0:99999:7:::\n")
    with pytest.raises(DataError) as info:
        read_json(secret, "a policy.json")
    assert "SECRETHASH" not in str(info.value) and "19000" not in str(info.value)
    assert str(info.value).endswith("invalid JSON (Expecting value); expected a policy.json")
