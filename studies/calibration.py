"""The calibration kernel: a fixed NumPy stream timed on one thread, the yardstick of wall times.

A run's wall time depends on the machine and its load as much as on the code. ``history`` stores
every family's wall time divided by this kernel's time measured in the same job on the same
machine (``wall_ratio``), so that a change of machine or of load moves both and the ratio stays.
The kernel streams ``SIZE`` doubles through a multiply-add ``REPEATS`` times (memory bound, as the
particle and sparse kernels are); its time is the best of ``TRIALS`` after one untimed pass (the least disturbed), in s.
"""
from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

KERNEL = "numpy-triad-2^20x20-v1"
SIZE = 1 << 20
REPEATS = 20
TRIALS = 5


def calibrate() -> dict:
    """{"kernel": KERNEL, "seconds": best time of the kernel}."""
    a = np.arange(SIZE, dtype=float)
    b = np.empty_like(a)
    best = float("inf")
    with threadpool_limits(limits=1):
        np.multiply(a, 1.0, out=b)  # untimed: the pages of both arrays touched once
        for _ in range(TRIALS):
            start = time.perf_counter()
            for _ in range(REPEATS):
                np.multiply(a, 1.000001, out=b)
                np.add(b, 0.5, out=a)
            best = min(best, time.perf_counter() - start)
    return {"kernel": KERNEL, "seconds": best}
