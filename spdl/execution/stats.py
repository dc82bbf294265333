"""Summaries of a sample of makespans: mean and standard deviation, percentiles, 95 % intervals.

The mean's interval is the normal one (``mean ± 1.96 s / sqrt(n)``); the percentiles' intervals are
percentile bootstraps (``BOOTSTRAP`` resamples) from a generator seeded by the run's seed, so the same
sample always gives the same intervals. The values are sorted first: the order in which episodes
finished never matters. Above ``BOOTSTRAP_UP_TO`` values the bootstrap (``BOOTSTRAP`` x n draws) would cost
gigabytes and minutes, and the order-statistic interval (the ranks ``nq ± 1.96 sqrt(nq(1-q))``, distribution
free) is as good there, so that one is used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

BOOTSTRAP = 2000
#: the largest sample bootstrapped (the resamples are drawn in blocks of at most ``BLOCK`` values)
BOOTSTRAP_UP_TO = 10_000
BLOCK = 2_000_000
Z95 = 1.959963984540054
Z99 = 2.5758293035489004
PERCENTILES = (50, 90, 99)


def summarize(values: list[float], seed: int = 0) -> dict[str, Any]:
    """``mean``, ``std``, ``min``, ``max``, ``mean_ci`` (95 %), ``mean_ci99``, ``pNN`` and ``pNN_ci`` (95 %)."""
    a = np.sort(np.asarray(values, dtype=float))
    n = len(a)
    out: dict[str, Any] = {"n": n}
    if not n:
        out.update({"mean": None, "std": None, "min": None, "max": None, "mean_ci": None, "mean_ci99": None})
        for q in PERCENTILES:
            out[f"p{q}"] = out[f"p{q}_ci"] = None
        return out
    mean = float(a.mean())
    std = float(a.std(ddof=1)) if n > 1 else 0.0
    half, half99 = Z95 * std / math.sqrt(n), Z99 * std / math.sqrt(n)
    out.update({"mean": mean, "std": std, "min": float(a[0]), "max": float(a[-1]),
                "mean_ci": [mean - half, mean + half], "mean_ci99": [mean - half99, mean + half99]})
    for q in PERCENTILES:
        out[f"p{q}"] = float(np.percentile(a, q))
    if n > BOOTSTRAP_UP_TO:
        for q in PERCENTILES:
            out[f"p{q}_ci"] = _order_interval(a, q / 100)
        return out
    rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed) % 2**63, spawn_key=(7,)))
    rows = max(1, BLOCK // n)
    boots: dict[int, list[np.ndarray]] = {q: [] for q in PERCENTILES}
    for first in range(0, BOOTSTRAP, rows):  # the same draws as one (BOOTSTRAP, n) array, in less memory
        resampled = a[rng.integers(0, n, size=(min(rows, BOOTSTRAP - first), n))] if n > 1 else a[None, :]
        for q in PERCENTILES:
            boots[q].append(np.percentile(resampled, q, axis=1))
    for q in PERCENTILES:
        boot = np.concatenate(boots[q])
        out[f"p{q}_ci"] = [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
    return out


def _order_interval(a: np.ndarray, q: float) -> list[float]:
    """The distribution-free 95 % interval of the ``q`` quantile of the sorted sample ``a``: the order
    statistics at ranks ``nq ± 1.96 sqrt(nq(1-q))`` (the binomial's normal approximation; n is large here)."""
    n = len(a)
    half = Z95 * math.sqrt(n * q * (1 - q))
    low, high = max(0, math.floor(n * q - half)), min(n - 1, math.ceil(n * q + half))
    return [float(a[low]), float(a[high])]


def share_interval(hits: int, n: int, z: float = Z95) -> list[float] | None:
    """The Wilson score interval (95 % by default) of a share ``hits / n``: it stays inside [0, 1] and is not
    empty at 0 or n hits, where the normal interval collapses (a deadline never missed in 100 episodes is not
    a certainty)."""
    if n <= 0:
        return None
    if hits <= 0 or hits >= n:  # the closed form at the ends, exactly: [0, z²/(n+z²)] and [n/(n+z²), 1]
        edge = z * z / (n + z * z)
        return [0.0, edge] if hits <= 0 else [1.0 - edge, 1.0]
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]
