"""Hook implementations of lfdkit-tablet: the ``tablet`` interface and ``lfdkit record tablet``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from lfdkit.plugin import Command, InterfaceSpec, LfdkitError, PositiveInt, hookimpl

#: the task variables asked for by default: those of tasks/letters.yaml
DEFAULT_VARIABLES = ("letter=C,G,N,S", "size=2,3,4,5,6")


class TabletSpec(InterfaceSpec):
    """Handwritten demonstrations recorded with ``lfdkit record tablet`` (one ``.npz`` per
    demonstration; channels ``x``, ``y`` in mm with ``y`` up and the origin at the end point,
    ``pressure``, ``tilt_x``, ``tilt_y`` in degrees, ``stroke``; the task variables the page asked
    for as attributes, e.g. ``letter`` and ``size``).

    Fields:
        folders: folders written by ``lfdkit record tablet --out``, relative to the task file.
        resample: this many evenly spaced samples in time per demonstration (default: as recorded).
    """

    file_fields: ClassVar[tuple[str, ...]] = ("folders",)
    type: Literal["tablet"] = "tablet"
    folders: list[str] = Field(min_length=1, description="folders written by `lfdkit record tablet --out`, "
                               "relative to the task file's folder")
    resample: PositiveInt | None = Field(None, description="evenly spaced samples in time per demonstration")

    @field_validator("folders")
    @classmethod
    def _not_blank(cls, folders: list[str]) -> list[str]:
        if any(not f.strip() for f in folders):
            raise ValueError("empty folder name")
        return folders

    @field_validator("resample")
    @classmethod
    def _two(cls, n: int | None) -> int | None:
        if n is not None and not 2 <= n <= 100_000:
            raise ValueError("resample must be between 2 and 100000 samples")
        return n

    def build(self) -> Any:
        from lfdkit_tablet.interface import TabletSource

        return TabletSource(folders=tuple(self.folders), resample=self.resample)


def _configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="folder the demonstrations are saved into "
                        "(created if missing; existing files are never replaced)")
    parser.add_argument("--var", action="append", default=None, metavar="NAME=V1,V2,...",
                        help="a task variable the page asks for, with its values "
                             f"(default: {' '.join(DEFAULT_VARIABLES)}; give --var none for none)")
    parser.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--px-per-mm", type=float, default=None,
                        help="screen scale (default: the CSS reference, 96/25.4 px per mm)")
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    parser.add_argument("--open", action="store_true", help="open the page in the default browser")


def _run(args: argparse.Namespace) -> int:
    from lfdkit_tablet.capture import CSS_PX_PER_MM, parse_variable
    from lfdkit_tablet.server import CaptureServer, Session

    texts = args.var if args.var is not None else list(DEFAULT_VARIABLES)
    variables = tuple(parse_variable(t) for t in texts if t != "none")
    if len({v.name for v in variables}) != len(variables):
        raise LfdkitError("--var: a variable is given twice")
    if args.px_per_mm is not None and not args.px_per_mm > 0:
        raise LfdkitError(f"--px-per-mm must be > 0, got {args.px_per_mm}")
    if not 0 <= args.port <= 65535:
        raise LfdkitError(f"--port must be between 0 and 65535, got {args.port}")
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise LfdkitError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)

    def saved(path: Path, samples: int, dropped: int) -> None:
        note = f", {dropped} sample(s) with a repeated timestamp dropped" if dropped else ""
        print(f"saved {path} ({samples} samples{note})", flush=True)

    session = Session(out=out, variables=variables, px_per_mm=args.px_per_mm or CSS_PX_PER_MM)
    server = CaptureServer(session, port=args.port, on_saved=saved)
    print(f"capture page: {server.url}\n(open it in a browser on this machine; Ctrl-C stops)", flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(server.url)
    server.start()
    try:
        deadline = None if args.seconds is None else time.monotonic() + args.seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        server.stop()
    print(f"{len(session.saved)} demonstration(s) saved in {out}; {session.refused} request(s) refused",
          file=sys.stderr)
    return 0


@hookimpl
def lfdkit_register_interfaces() -> list[type]:
    return [TabletSpec]


@hookimpl
def lfdkit_register_commands() -> list[Command]:
    return [Command("record tablet", "serve a page that records handwritten demonstrations", _configure, _run)]
