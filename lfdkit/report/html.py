"""``report.html``: one self-contained page of a run, beside ``report.json``.

The page holds the task file (as written), the metrics table (with units), the timings, every
PNG plot of the run folder and, for robot runs, an animation: an image sequence written by a
backend as ``<name>_0.png``, ``<name>_1.png``, ... (at least two) becomes an animated GIF
(Pillow). Images are embedded as ``data:`` URIs, so the one file opens offline, anywhere,
with nothing beside it; its Content-Security-Policy allows no script and no network access.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

_SEQUENCE = re.compile(r"^(?P<stem>.+)_(?P<index>\d+)\.png$")
#: at most this many frames of one sequence go into its animation
MAX_FRAMES = 120


def image_sequences(names: Iterable[str]) -> tuple[dict[str, list[str]], list[str]]:
    """PNG names split into sequences (stem -> names in index order, two or more frames) and
    single images (the rest, in the order given)."""
    groups: dict[str, list[tuple[int, str]]] = {}
    pngs = [n for n in names if n.lower().endswith(".png")]
    for name in pngs:
        m = _SEQUENCE.match(name)
        if m:
            groups.setdefault(m.group("stem"), []).append((int(m.group("index")), name))
    sequences = {stem: [n for _, n in sorted(items)] for stem, items in groups.items() if len(items) >= 2}
    in_sequence = {n for names_ in sequences.values() for n in names_}
    return sequences, [n for n in pngs if n not in in_sequence]


def gif_bytes(frames: list[Path], ms_per_frame: int = 700) -> bytes:
    """An animated GIF (looping) of the PNG ``frames``, each resized to the first one's size."""
    from PIL import Image

    images = []
    for path in frames[:MAX_FRAMES]:
        with Image.open(path) as im:
            images.append(im.convert("RGB"))
    size = images[0].size
    images = [im if im.size == size else im.resize(size) for im in images]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)
    return buf.getvalue()


def _data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return ", ".join(_cell(v) for v in value[:12]) + (" ..." if len(value) > 12 else "")
    return html.escape(str(value))


def _table(rows: Iterable[tuple[str, ...]], header: tuple[str, ...]) -> str:
    out = ["<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr></thead><tbody>"]
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


STYLE = """
body { font: 15px/1.45 system-ui, sans-serif; max-width: 1100px; margin: 1.5em auto; padding: 0 1em; color: #111; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ccd; }
table { border-collapse: collapse; margin: 0.5em 0; } td, th { border: 1px solid #ccd; padding: 0.2em 0.6em; text-align: left; }
th { background: #eef; } pre { background: #f6f6fa; padding: 0.8em; overflow-x: auto; font-size: 13px; }
figure { margin: 1em 0; } img { max-width: 100%; border: 1px solid #ddd; } figcaption { color: #555; font-size: 13px; }
"""


def render(report: Mapping[str, Any], folder: Path, task_text: str | None) -> str:
    """The page of the run whose ``report.json`` content is ``report`` and whose files are in
    ``folder`` (the PNGs listed in ``report["artifacts"]`` that exist there)."""
    name = str(report.get("task", "run"))
    metrics = report.get("metrics") or {}
    units = (report.get("details") or {}).get("metric_units") or {}
    parts = [f"<h1>lfdkit run: {html.escape(name)}</h1>",
             f"<p>lfdkit {html.escape(str(report.get('lfdkit_version', '')))}, seed "
             f"{html.escape(str(report.get('seed', '')))}; {report.get('n_demonstrations', '?')} demonstrations"
             f" ({report.get('n_holdout', 0)} held out). Outputs: "
             f"{html.escape(', '.join(map(str, report.get('outputs') or [])))}.</p>"]
    scalar = [(k, v) for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if scalar:
        parts.append("<h2>Metrics</h2>")
        parts.append(_table(((html.escape(k), _cell(v), html.escape(str(units.get(k) or ""))) for k, v in scalar),
                            ("metric", "value", "unit")))
    listed = [(k, v) for k, v in metrics.items() if isinstance(v, list)]
    if listed:
        parts.append(_table(((html.escape(k), _cell(v)) for k, v in listed), ("per fold", "values")))
    timings = report.get("timings_s") or {}
    if timings:
        parts.append("<h2>Timings</h2>")
        parts.append(_table(((html.escape(k), _cell(v)) for k, v in timings.items()), ("stage", "seconds")))
    sequences, singles = image_sequences(report.get("artifacts") or [])
    present = [n for n in singles if (folder / n).is_file()]
    if sequences:
        parts.append("<h2>Robot</h2>")
        for stem, frames in sequences.items():
            paths = [folder / f for f in frames if (folder / f).is_file()]
            if len(paths) >= 2:
                uri = _data_uri(gif_bytes(paths), "image/gif")
                parts.append(f'<figure><img alt="{html.escape(stem)} animation" src="{uri}">'
                             f"<figcaption>{html.escape(stem)}: {len(paths)} frames</figcaption></figure>")
    if present:
        parts.append("<h2>Plots</h2>")
        for n in present:
            uri = _data_uri((folder / n).read_bytes(), "image/png")
            parts.append(f'<figure><img alt="{html.escape(n)}" src="{uri}"><figcaption>{html.escape(n)}'
                         "</figcaption></figure>")
    if task_text is not None:
        parts.append("<h2>Task file</h2><pre>" + html.escape(task_text) + "</pre>")
    fit = (report.get("details") or {}).get("fit")
    if fit:
        parts.append("<h2>Fit</h2><pre>" + html.escape(json.dumps(fit, indent=2, default=str)[:20000]) + "</pre>")
    csp = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"
    return ("<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta http-equiv=\"Content-Security-Policy\" content=\"{csp}\"><link rel=\"icon\" href=\"data:,\">"
            f"<title>lfdkit: {html.escape(name)}</title><style>{STYLE}</style></head><body>"
            + "\n".join(parts) + "</body></html>\n")
