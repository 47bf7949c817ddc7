"""Shared helpers of the benchmark scripts."""

from __future__ import annotations

import os
import time


def one_core() -> None:
    """Pin the thread pools to one thread (call before importing numpy)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"


def best(fn, repeat: int) -> float:
    """The shortest of ``repeat`` runs of ``fn()``, in seconds."""
    t = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t
