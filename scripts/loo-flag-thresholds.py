#!/usr/bin/python3
"""Leave-one-out's flag thresholds (lib/src/fit/error_prediction.cpp, docs/math.md,
"Flagged landmarks"): for each number of landmarks n, the 95th percentile of the largest
fold distance over its predicted error, max_j d_j / e_j, in sets with no misplaced
landmark, so that such a set shows a flag in 5 % of cases at every n. The sets are the
tool's own leave-one-out (the Python module) on two kinds of configuration: a long bone's
(spreads 15, 15, 120 mm; the picking error on the subject only) and a compact one (50 mm
each way; error on both sides); the larger percentile of the two is the table's.
    PYTHONPATH=build/python python3 scripts/loo-flag-thresholds.py"""
import warnings

import numpy as np
import osteoscale

# Some clean sets show a flag, 5 % of them by construction: their warnings are the
# quantity measured here, not news.
warnings.simplefilter("ignore", osteoscale.Warning)
rng = np.random.default_rng(1995)


def rotation() -> np.ndarray:
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def largest_ratio(n: int, spreads: np.ndarray, source_noise: float) -> float:
    x = rng.normal(size=(n, 3)) * spreads
    y = 1.1 * x @ rotation().T + 5.0 + rng.normal(size=(n, 3)) / np.sqrt(3.0)
    x = x + rng.normal(size=(n, 3)) * source_noise
    loo = osteoscale.leave_one_out(x, y)
    kept = ~loo.degenerate
    return float(np.max(loo.distance[kept] / loo.predicted_error[kept]))


for n in [4, 5, 6, 8, 12, 20, 36, 100, 300, 1000]:
    trials = 4000 if n <= 36 else 1000
    q95 = []
    for spreads, noise in [(np.array([15.0, 15.0, 120.0]), 0.0), (np.array([50.0, 50.0, 50.0]), 0.5)]:
        ratios = [largest_ratio(n, spreads, noise) for _ in range(trials)]
        q95.append(np.quantile(ratios, 0.95))
    print(f"{n:5d} {max(q95):.2f}   (long bone {q95[0]:.3f}, compact {q95[1]:.3f})", flush=True)
