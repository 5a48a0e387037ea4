"""The capture server: a page on 127.0.0.1 that saves each demonstration into a folder.

Security model (the page runs in the user's own browser, on the user's own machine):

* the server binds to 127.0.0.1 only, and answers only requests whose ``Host`` is
  ``127.0.0.1:PORT`` or ``localhost:PORT`` (no DNS rebinding);
* a random token (``secrets.token_urlsafe``) is made per session; the page is served only at
  ``/?token=TOKEN``, and a demonstration is accepted only with the token in the
  ``X-Lfdkit-Token`` header and an ``Origin`` header naming this server;
* request bodies are limited (``max_bytes``, default 4 MiB) and refused before being read;
* the server makes every file name itself, from the declared variable values and a counter;
  nothing in a request names a file, and an existing file is never replaced (the name is
  claimed with ``O_CREAT | O_EXCL``, which fails if it exists).
"""

from __future__ import annotations

import hmac
import http.server
import json
import os
import secrets
import threading
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from lfdkit.plugin import DataError, write_npz

from lfdkit_tablet.capture import CSS_PX_PER_MM, Variable, to_demonstration

MAX_BYTES = 4 * 1024 * 1024
API_PATH = "/api/demonstrations"


@dataclass
class Session:
    """What one capture session saves and where."""

    out: Path
    variables: tuple[Variable, ...]
    px_per_mm: float = CSS_PX_PER_MM
    max_bytes: int = MAX_BYTES
    token: str = field(default_factory=lambda: secrets.token_urlsafe(32))
    saved: list[Path] = field(default_factory=list)
    refused: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def save(self, payload: Any) -> tuple[Path, int, int]:
        """Save one page payload as a new ``.npz`` file; returns (path, samples, dropped)."""
        with self._lock:
            demo, dropped = to_demonstration(payload, self.variables, "pending", self.px_per_mm)
            stem = "-".join(str(demo.attrs[v.name]) for v in self.variables) or "demo"
            final = self._claim(stem)
            tmp = self.out / f".incoming-{secrets.token_hex(8)}.npz"
            try:
                write_npz(demo.replace(name=final.stem), tmp)
                os.replace(tmp, final)  # onto the empty placeholder this call created
            except BaseException:
                tmp.unlink(missing_ok=True)
                final.unlink(missing_ok=True)
                raise
            self.saved.append(final)
            return final, len(demo.t), dropped

    def _claim(self, stem: str) -> Path:
        """Create ``DIR/<stem>-<k>.npz`` (empty) for the first free k: ``O_EXCL`` never opens a
        name that exists, so no earlier demonstration (or other file) is ever replaced."""
        k = 1
        while True:
            final = self.out / f"{stem}-{k:03d}.npz"
            try:
                os.close(os.open(final, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
            except FileExistsError:
                k += 1
                continue
            return final


def page_html(session: Session) -> tuple[str, str]:
    """The capture page for ``session`` and the nonce of its inline script."""
    nonce = secrets.token_urlsafe(16)
    config = {"token": session.token, "api": API_PATH,
              "variables": [{"name": v.name, "choices": list(v.choices)} for v in session.variables]}
    text = resources.files("lfdkit_tablet").joinpath("page.html").read_text(encoding="utf-8")
    blob = json.dumps(config).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    return text.replace("__CONFIG__", blob).replace("__NONCE__", nonce), nonce


class _Handler(http.server.BaseHTTPRequestHandler):
    server: "CaptureServer"
    server_version = "lfdkit-tablet"
    sys_version = ""

    def log_message(self, format: str, *args: Any) -> None:  # quiet; the CLI prints what matters
        pass

    # --------------------------------------------------------------- checks
    def _host_ok(self) -> bool:
        port = self.server.server_address[1]
        return self.headers.get("Host", "") in (f"127.0.0.1:{port}", f"localhost:{port}")

    def _origin_ok(self) -> bool:
        port = self.server.server_address[1]
        return self.headers.get("Origin", "") in (f"http://127.0.0.1:{port}", f"http://localhost:{port}")

    def _token_ok(self, given: str | None) -> bool:
        return given is not None and hmac.compare_digest(given.encode(), self.server.session.token.encode())

    def _send(self, status: int, body: bytes, content_type: str, extra: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("Referrer-Policy", "no-referrer")  # the token is in the page's URL
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("X-Frame-Options", "DENY")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj: dict[str, Any]) -> None:
        self._send(status, json.dumps(obj).encode(), "application/json")

    def _refuse(self, status: int, why: str) -> None:
        self.server.session.refused += 1
        self._json(status, {"error": why})

    # --------------------------------------------------------------- routes
    def do_GET(self) -> None:
        if not self._host_ok():
            return self._refuse(403, "wrong Host")
        url = urlsplit(self.path)
        if url.path != "/":
            return self._refuse(404, "not found")
        token = parse_qs(url.query).get("token", [None])[0]
        if not self._token_ok(token):
            return self._refuse(403, "missing or wrong token")
        html, nonce = page_html(self.server.session)
        csp = (f"default-src 'none'; script-src 'nonce-{nonce}'; style-src 'nonce-{nonce}'; "
               "connect-src 'self'; img-src 'self' data:; base-uri 'none'; form-action 'none'; "
               "frame-ancestors 'none'")
        self._send(200, html.encode("utf-8"), "text/html; charset=utf-8", {"Content-Security-Policy": csp})

    def do_POST(self) -> None:
        if not self._host_ok():
            return self._refuse(403, "wrong Host")
        if urlsplit(self.path).path != API_PATH:
            return self._refuse(404, "not found")
        if not self._token_ok(self.headers.get("X-Lfdkit-Token")):
            return self._refuse(403, "missing or wrong token")
        if not self._origin_ok():
            return self._refuse(403, "wrong or missing Origin")
        if not self.headers.get("Content-Type", "").startswith("application/json"):
            return self._refuse(415, "expected application/json")
        try:
            length = int(self.headers.get("Content-Length", ""))
        except ValueError:
            return self._refuse(411, "Content-Length required")
        if length < 0 or length > self.server.session.max_bytes:
            self.close_connection = True  # the body is not read
            return self._refuse(413, f"request larger than {self.server.session.max_bytes} bytes")
        body = self.rfile.read(length)
        try:
            payload = json.loads(body.decode("utf-8"), parse_constant=_no_constant)
            path, n, dropped = self.server.session.save(payload)
        except (UnicodeDecodeError, ValueError) as exc:
            return self._refuse(400, f"not valid JSON: {exc}")
        except DataError as exc:
            return self._refuse(400, str(exc))
        self.server.on_saved(path, n, dropped)
        self._json(201, {"saved": path.name, "samples": n, "dropped": dropped})

    def do_PUT(self) -> None:
        self._refuse(405, "method not allowed")

    do_DELETE = do_PATCH = do_PUT


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


class CaptureServer(http.server.ThreadingHTTPServer):
    """HTTP server of one capture session, on 127.0.0.1 (``port`` 0: a free port)."""

    daemon_threads = True
    allow_reuse_address = False

    def __init__(self, session: Session, port: int = 0, on_saved: Any = None):
        self.session = session
        self._on_saved = on_saved
        super().__init__(("127.0.0.1", port), _Handler)

    @property
    def url(self) -> str:
        """The page's address, token included (give it only to the person recording)."""
        return f"http://127.0.0.1:{self.server_address[1]}/?token={self.session.token}"

    def on_saved(self, path: Path, samples: int, dropped: int) -> None:
        if self._on_saved is not None:
            self._on_saved(path, samples, dropped)

    def start(self) -> threading.Thread:
        """Serve in a background thread (tests, notebooks); stop with :meth:`stop`."""
        thread = threading.Thread(target=self.serve_forever, name="lfdkit-tablet", daemon=True)
        thread.start()
        return thread

    def stop(self) -> None:
        self.shutdown()
        self.server_close()
