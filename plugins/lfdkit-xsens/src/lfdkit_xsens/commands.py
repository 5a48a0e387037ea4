"""``lfdkit xsens record | replay | generate`` (registered through ``lfdkit_register_commands``).

Plumbing only: argument parsing, files, printing; the work is done by :mod:`stream`,
:mod:`mvnx`, :mod:`motion` and :mod:`recording`.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from lfdkit.plugin import Command, DataError, read_npz, write_npz

from lfdkit_xsens.mxtp import DEFAULT_PORT, MAX_ITEMS_PER_DATAGRAM
from lfdkit_xsens.recording import Motion


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port {text!r} is not an integer") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} is outside 0-65535")
    return port


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (x > 0 and math.isfinite(x)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive, finite number")
    return x


def load_motion(path: str | os.PathLike[str]) -> Motion:
    """A motion from a ``.mvnx`` file or an lfdkit ``.npz`` Xsens recording."""
    from lfdkit_xsens.mvnx import read_mvnx
    from lfdkit_xsens.recording import from_demonstration

    path = Path(path)
    if path.suffix.lower() == ".mvnx":
        return read_mvnx(path).motion
    if path.suffix.lower() == ".npz":
        return from_demonstration(read_npz(path))
    raise DataError(f"{path}: expected a .mvnx or .npz file")


def save_motion(motion: Motion, path: str | os.PathLike[str], attrs: dict[str, float | int | str]) -> Path:
    """Write ``motion`` as ``.mvnx`` or ``.npz`` (by suffix); never replaces an existing file."""
    from lfdkit_xsens.mvnx import write_mvnx
    from lfdkit_xsens.recording import to_demonstration

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mvnx", ".npz"):
        raise DataError(f"{path}: the output must end in .mvnx or .npz")
    if not path.parent.is_dir():
        raise DataError(f"{path}: folder {path.parent} does not exist")
    if suffix == ".mvnx":
        return write_mvnx(motion, path, label=str(attrs.get("label", path.stem)),
                          comment=", ".join(f"{k}={v}" for k, v in attrs.items()))
    demo = to_demonstration(motion, path.stem, attrs)
    try:
        with open(path, "xb"):  # claim the name: an existing file is never replaced
            pass
    except FileExistsError:
        raise DataError(f"{path} exists; not overwriting it") from None
    try:
        return write_npz(demo, path)
    except BaseException:
        path.unlink(missing_ok=True)  # the empty file we created
        raise


def _check_out(path: str) -> None:
    if Path(path).suffix.lower() not in (".mvnx", ".npz"):
        raise DataError(f"{path}: the output must end in .mvnx or .npz")
    if os.path.lexists(path):
        raise DataError(f"{path} exists; not overwriting it")


# ---------------------------------------------------------------------- record
def _configure_record(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=_port, default=DEFAULT_PORT, help=f"UDP port (default {DEFAULT_PORT})")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; "
                   "0.0.0.0 for a stream from another machine)")
    p.add_argument("--seconds", type=_positive, required=True, help="how long to record")
    p.add_argument("--out", required=True, help="output file, .npz (lfdkit demonstration) or .mvnx")
    p.add_argument("--unit", choices=("auto", "cm", "m"), default="auto",
                   help="position unit of the stream (default auto: decided from the body's extent)")
    p.add_argument("--max-samples", type=int, default=None, help="stop after this many kept samples")
    p.add_argument("--idle-stop", type=_positive, default=None,
                   help="stop after this many seconds without a datagram (once one arrived)")


def _run_record(args: argparse.Namespace) -> int:
    from lfdkit_xsens.stream import Recorder

    _check_out(args.out)
    with Recorder(args.port, args.host, args.unit) as rec:
        print(f"listening on UDP {args.host}:{rec.port} for {args.seconds:g} s", flush=True)
        result = rec.run(args.seconds, args.max_samples, args.idle_stop)
    print(result.summary())
    attrs: dict[str, float | int | str] = {"source": "xsens-mvn-stream", "stream_unit": result.unit or "?",
                                           "kept_samples": len(result.samples)}
    attrs.update({f"dropped_{k}": v for k, v in result.drops.as_dict().items()})
    out = save_motion(result.motion(), args.out, attrs)
    print(f"wrote {out}")
    return 0


# ---------------------------------------------------------------------- replay
def _faults(text: str) -> dict[str, float]:
    from lfdkit_xsens.faults import FAULTS

    rates: dict[str, float] = {}
    for part in filter(None, text.split(",")):
        name, _, value = part.partition("=")
        if name not in FAULTS:
            raise argparse.ArgumentTypeError(f"unknown fault {name!r}; known: {', '.join(FAULTS)}")
        try:
            rates[name] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"fault {name!r}: rate {value!r} is not a number") from None
        if not 0 <= rates[name] <= 1:
            raise argparse.ArgumentTypeError(f"fault {name!r}: rate {value} is outside 0-1")
    if sum(rates.values()) > 1:
        raise argparse.ArgumentTypeError("fault rates must sum to at most 1")
    return rates


def _configure_replay(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help=".mvnx file or .npz Xsens recording")
    p.add_argument("--port", type=_port, default=DEFAULT_PORT, help=f"UDP port on 127.0.0.1 (default {DEFAULT_PORT})")
    p.add_argument("--speed", type=_positive, default=1.0, help="times real time (default 1)")
    p.add_argument("--unit", choices=("cm", "m"), default="cm", help="position unit sent (default cm)")
    p.add_argument("--items-per-datagram", type=int, default=23,
                   help=f"segments per datagram, 1-{MAX_ITEMS_PER_DATAGRAM} (default 23: one datagram a sample)")
    p.add_argument("--faults", type=_faults, default=None,
                   help="inject faults for tests, e.g. drop=0.02,duplicate=0.02,late=0.01,truncate=0.01,"
                        "corrupt=0.01,garbage=0.02,swap=0.01 (per-sample rates)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault injection")


def _run_replay(args: argparse.Namespace) -> int:
    import numpy as np

    from lfdkit_xsens.faults import random_plan
    from lfdkit_xsens.stream import replay

    if not 1 <= args.items_per_datagram <= MAX_ITEMS_PER_DATAGRAM:
        raise DataError(f"--items-per-datagram must be 1-{MAX_ITEMS_PER_DATAGRAM}, got {args.items_per_datagram}")
    motion = load_motion(args.file)
    plan = None
    if args.faults:
        if "swap" in args.faults and args.items_per_datagram >= 23:
            raise DataError("fault 'swap' needs --items-per-datagram below 23 (two datagrams a sample)")
        plan = random_plan(motion.t.size, args.faults, np.random.default_rng(args.seed))
    n = replay(motion, args.port, args.speed, args.unit, args.items_per_datagram, plan, args.seed)
    faults = "" if not plan else f", faults on {len(plan)} samples: " + ", ".join(
        f"{k} {sum(v == k for v in plan.values())}" for k in sorted(set(plan.values())))
    print(f"sent {n} datagrams ({motion.t.size} samples) to 127.0.0.1:{args.port}{faults}")
    return 0


# ---------------------------------------------------------------------- generate
def _configure_generate(p: argparse.ArgumentParser) -> None:
    p.add_argument("motion", choices=("spiral", "walk"), help="which motion")
    p.add_argument("--out", required=True, help="output file, .mvnx or .npz")
    p.add_argument("--height", type=_positive, default=1.75, help="body height, m (default 1.75)")
    p.add_argument("--duration", type=_positive, default=None, help="s (default: spiral 10, walk 20)")
    p.add_argument("--rate", type=_positive, default=60.0, help="frames per second (default 60)")


def _run_generate(args: argparse.Namespace) -> int:
    from lfdkit_xsens import motion as gen

    _check_out(args.out)
    if not 0.5 <= args.height <= 2.5:
        raise DataError(f"--height {args.height:g} m is outside 0.5-2.5 m")
    if args.rate > 1000:
        raise DataError(f"--rate {args.rate:g} is above 1000 frames/s (MVNX times are whole ms)")
    model = gen.HumanModel(args.height)
    if args.motion == "spiral":
        m = gen.spiral(model, duration=args.duration or 10.0, rate=args.rate)
    else:
        m = gen.walk(model, duration=args.duration or 20.0, rate=args.rate)
    out = save_motion(m, args.out, {"source": f"generated-{args.motion}", "label": args.motion,
                                    "height_m": args.height})
    print(f"wrote {out} ({m.t.size} frames, {m.t[-1]:g} s)")
    return 0


def commands() -> list[Command]:
    return [
        Command("xsens record", "record an Xsens MVN network stream (MXTP02) into a demonstration",
                _configure_record, _run_record),
        Command("xsens replay", "stream a recording or MVNX file as MXTP02 to 127.0.0.1",
                _configure_replay, _run_replay),
        Command("xsens generate", "generate human motion (spiral, walk) from a kinematic model",
                _configure_generate, _run_generate),
    ]
