"""The capture server: token, Origin, Host, size limit, file names, no overwrite; the interface."""

from __future__ import annotations

import http.client
import json
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.plugin import DataError, Demonstration, write_npz
from lfdkit_tablet.capture import parse_variable
from lfdkit_tablet.interface import TabletSource
from lfdkit_tablet.server import API_PATH, CaptureServer, Session

PAYLOAD = {"variables": {"letter": "C", "size": 2}, "pointer_type": "mouse",
           "strokes": [[[10.0, 20.0, 100.0, 0.5, 0, 0], [20.0, 25.0, 116.0, 0.5, 0, 0],
                        [30.0, 22.0, 132.0, 0.5, 0, 0]]]}


@pytest.fixture
def server(tmp_path):
    (tmp_path / "letters").mkdir()
    session = Session(out=tmp_path / "letters", variables=(parse_variable("letter=C,S"), parse_variable("size=2,3")),
                      max_bytes=10_000)
    srv = CaptureServer(session)
    srv.start()
    yield srv
    srv.stop()


def _request(srv, method="POST", path=API_PATH, body=None, token=True, origin=True, host=None, headers=None):
    port = srv.server_address[1]
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    h = {"Content-Type": "application/json"}
    if token:
        h["X-Lfdkit-Token"] = srv.session.token if token is True else token
    if origin:
        h["Origin"] = f"http://127.0.0.1:{port}" if origin is True else origin
    if host is not None:
        h["Host"] = host
    h.update(headers or {})
    data = json.dumps(PAYLOAD if body is None else body).encode() if method == "POST" else None
    conn.request(method, path, body=data, headers=h)
    res = conn.getresponse()
    out = res.status, res.read()
    conn.close()
    return out


def test_saves_with_server_made_names_and_never_overwrites(server, tmp_path):
    out = server.session.out
    foreign = Demonstration(name="mine", t=[0.0, 1.0], channels={"x": [1.0, 2.0]})
    write_npz(foreign, out / "C-2-001.npz")  # a file the user already has
    before = (out / "C-2-001.npz").read_bytes()
    status, body = _request(server)
    assert status == 201, body
    assert json.loads(body)["saved"] == "C-2-002.npz"
    status, body = _request(server)
    assert json.loads(body)["saved"] == "C-2-003.npz"
    assert (out / "C-2-001.npz").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["C-2-001.npz", "C-2-002.npz", "C-2-003.npz"]


@pytest.mark.parametrize("kw, status", [
    ({"token": False}, 403), ({"token": "x" * 43}, 403), ({"origin": False}, 403),
    ({"origin": "http://evil.example"}, 403), ({"host": "evil.example"}, 403),
    ({"path": "/api/other"}, 404), ({"body": {"variables": {"letter": "Q", "size": 2}, "strokes": []}}, 400),
    ({"headers": {"Content-Type": "text/plain"}}, 415),
])
def test_refused_requests_write_nothing(server, tmp_path, kw, status):
    out = server.session.out
    got, body = _request(server, **kw)
    assert got == status, body
    assert not list(out.iterdir())


def test_request_size_is_limited_before_reading(server, tmp_path):
    out = server.session.out
    big = dict(PAYLOAD, strokes=[[[1.0, 2.0, float(i), 0.5, 0, 0] for i in range(2000)]])
    got, body = _request(server, body=big)
    assert got == 413 and b"larger than" in body
    assert not list(out.iterdir())


def test_page_needs_the_token(server):
    port = server.server_address[1]
    assert _request(server, "GET", "/", token=False)[0] == 403
    status, body = _request(server, "GET", f"/?token={server.session.token}")
    assert status == 200 and b"pointerdown" in body and server.session.token.encode() in body
    assert _request(server, "GET", f"/?token={server.session.token}", host=f"evil:{port}")[0] == 403


def test_interface_reads_the_folder(server, tmp_path):
    out = server.session.out
    for letter in ("C", "S"):
        _request(server, body=dict(PAYLOAD, variables={"letter": letter, "size": 3}))
    demos = TabletSource(folders=(str(out),)).load()
    assert [d.name for d in demos] == ["C-3-001", "S-3-001"]
    assert [d.attrs["letter"] for d in demos] == ["C", "S"]
    np.testing.assert_allclose(demos[0]["x"][-1], 0.0)
    built = lfdkit.build("interface", {"type": "tablet", "folders": ["letters"], "resample": 5})
    assert all(len(d.t) == 5 for d in built.load(base_dir=tmp_path))


def test_interface_contract(server, tmp_path):
    from lfdkit.testing import check_interface

    _request(server)
    _request(server, body=dict(PAYLOAD, variables={"letter": "S", "size": 3}))
    demos = check_interface({"type": "tablet", "folders": ["letters"]}, base_dir=tmp_path)
    assert len(demos) == 2


def test_interface_errors(tmp_path):
    with pytest.raises(DataError, match="no such folder"):
        TabletSource(folders=("missing",)).load(base_dir=tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no recorded demonstrations"):
        TabletSource(folders=("empty",)).load(base_dir=tmp_path)
    (tmp_path / "other").mkdir()
    write_npz(Demonstration(name="x", t=[0.0, 1.0], channels={"x": [0.0, 1.0]}), tmp_path / "other" / "x.npz")
    with pytest.raises(DataError, match="not a tablet recording"):
        TabletSource(folders=("other",)).load(base_dir=tmp_path)
