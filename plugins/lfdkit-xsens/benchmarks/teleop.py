"""Teleoperation figures: the spiral (with a scripted push) and the walk, in real time at 100 Hz.

    python plugins/lfdkit-xsens/benchmarks/teleop.py OUT_DIR [--repeat N]

Prints one JSON line: per run the metrics of lfdkit_xsens.teleop_report.teleop_metrics
(medians over the repeats for the timings), the 1-min load average before and after, and the
number of CPUs; writes the figures and GIFs of the first repeat into OUT_DIR.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from lfdkit_xsens.motion import spiral, walk
from lfdkit_xsens.teleop import Push, TeleopConfig, run_teleop
from lfdkit_xsens.teleop_report import animate_run, plot_run, teleop_metrics


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=False)
    runs = {"spiral": (spiral(duration=12.0), Push(2.0, 1.5, (0.0, 20.0, 0.0))), "walk": (walk(duration=20.0), None)}
    result: dict[str, object] = {"load_average_1min_before": os.getloadavg()[0], "cpus": os.cpu_count()}
    for name, (motion, push) in runs.items():
        reps = []
        for r in range(args.repeat):
            cfg = TeleopConfig(realtime=True, push=push)
            log, _ = run_teleop(motion, cfg)
            a = log.arrays()
            pw = None if push is None else (push.start_s, push.duration_s)
            reps.append(teleop_metrics(a, 0.01, cfg.admittance.k_min, cfg.admittance.k_max, pw))
            if r == 0:
                plot_run(a, out, name, pw)
                animate_run(a, out / f"teleop_{name}.gif")
        result[name] = {k: float(np.median([m[k] for m in reps])) for k in reps[0]}
    result["load_average_1min_after"] = os.getloadavg()[0]
    line = json.dumps(result)
    (out / "teleop_bench.json").write_text(line + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
