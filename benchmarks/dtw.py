"""Timing of lfdkit's DTW: a 1000 x 1000 warping path (target <= 20 ms), 1-D and 3-D.

Run: ``python benchmarks/dtw.py``. Prints one line per case, then one JSON line of figures.
The time covers the cumulative distance matrix (compiled dtaidistance kernel, Euclidean local
distance) and the backtracking of Algorithm 5; the best of ``--repeat`` runs is reported.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from lfdkit.alignment.dtw import cumulative_cost, dtw, warping_path


def best_time(fn, repeat: int) -> float:
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    figures = {"n": args.n, "target_ms": 20.0}
    for dim in (1, 3):
        a = np.cumsum(rng.normal(size=(args.n, dim)), axis=0).squeeze()
        b = np.cumsum(rng.normal(size=(args.n, dim)), axis=0).squeeze()
        total = best_time(lambda: dtw(a, b), args.repeat)
        gamma = cumulative_cost(a, b)
        matrix = best_time(lambda: cumulative_cost(a, b), args.repeat)
        back = best_time(lambda: warping_path(gamma), args.repeat)
        print(f"{args.n}x{args.n} d={dim}: warping path {1e3 * total:.2f} ms "
              f"(matrix {1e3 * matrix:.2f} ms, backtracking {1e3 * back:.2f} ms)")
        figures[f"path_ms_d{dim}"] = round(1e3 * total, 3)
        figures[f"matrix_ms_d{dim}"] = round(1e3 * matrix, 3)
        figures[f"backtrack_ms_d{dim}"] = round(1e3 * back, 3)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
