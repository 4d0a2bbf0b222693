#!/usr/bin/python3
"""The cohort page's outlier thresholds (lib/src/core/statistics.cpp, docs/batch.md):
for each cohort size n, the 95th percentile of the largest |x - median| / (1.4826 MAD)
among n standard normal values, from 20,000 draws (4,000 above n = 100).
    python3 scripts/outlier-thresholds.py"""
import numpy as np

rng = np.random.default_rng(7)
for n in [8, 10, 12, 15, 20, 30, 50, 100, 200, 500, 1000, 2000]:
    trials = 20000 if n <= 100 else 4000
    v = rng.normal(size=(trials, n))
    m = np.median(v, axis=1, keepdims=True)
    mad = 1.4826 * np.median(np.abs(v - m), axis=1, keepdims=True)
    z = np.max(np.abs(v - m) / mad, axis=1)
    print(f"{n:5d} {np.quantile(z, 0.95):.2f}   (3 robust SDs flag {np.mean(z > 3):.0%} of clean cohorts)")
