"""Stage 1: duration distributions → probability mass functions over ticks.

A pmf is a 1-d numpy array ``p`` with ``p[k]`` the probability of lasting
exactly ``k`` ticks (``docs/backends/mdp.md``, "Durations"):

* a constant (or a degenerate normal / uniform / triangular, or a discrete
  table) is rounded to ticks exactly as :class:`spdl.semantics.timing.Timing` rounds:
  ``round(value / tick)``, at least one tick when positive — so on
  deterministic models the MDP and CP-SAT see the same integers;
* a continuous distribution gets the mass of each interval
  ``[(k - 0.5) tick, (k + 0.5) tick)`` of its (clipped) density (its class's
  ``cdf`` and ``support``, :mod:`spdl.distributions`); the mass below
  half a tick goes to one tick, since a positive duration lasts at least one
  tick (minor-failure delays keep their mass at 0: a delay may be none);
* tails below ``tail`` (total) are cut and the rest renormalised;
* a minor failure (probability ``q``, delay ``L``) folds into an attempt:
  ``A' = (1 - q) A + q (A * L)`` (``*`` is convolution);
* a major failure (probability ``p``) restarts the operation: the total time of
  the geometric number of attempts is ``sum_n (1 - p) p^(n-1) A'^(*n)``
  (:func:`compound`), cut where the remaining mass is below ``tail``;
* a job's duration is the maximum of its operations' independent durations:
  the product of their cumulative distributions (:func:`maximum`).
"""

from __future__ import annotations

import math

import numpy as np

from spdl import distributions as d

#: the default tail mass cut from each pmf
TAIL = 1e-9


def timing_ticks(value: float, tick: float) -> int:
    """``value`` in ticks as :class:`spdl.semantics.timing.Timing` rounds a duration."""
    ticks = round(value / tick)
    if value > 0:
        ticks = max(1, ticks)
    return int(ticks)


def point(k: int) -> np.ndarray:
    p = np.zeros(k + 1)
    p[k] = 1.0
    return p


def pmf(dist: d.Distribution, tick: float, tail: float = TAIL, *, at_least_one: bool = True) -> np.ndarray:
    """The pmf over ticks of ``dist`` (a duration when ``at_least_one``, else a delay)."""
    atoms = dist.atoms()  # a constant or a table: each value rounded
    if atoms is not None:
        out: dict[int, float] = {}
        for v, q in atoms:
            if q > 0:
                k = _rounded(v, tick, at_least_one)
                out[k] = out.get(k, 0.0) + q
        p = np.zeros(max(out) + 1)
        for k, q in out.items():
            p[k] = q
        return trim(p / p.sum(), tail)
    if dist.is_deterministic:  # normal with std 0, uniform or triangular with low == high
        value = dist.mean()
        return point(_rounded(value, tick, at_least_one))
    cdf, (low, high) = dist.cdf, dist.support()  # the clipped variable's CDF and where its mass lies
    k_hi = int(math.ceil(high / tick + 0.5)) + 1
    k_lo = max(0, int(math.floor(low / tick - 0.5)) - 1)
    edges = (np.arange(k_lo, k_hi + 1) + 0.5) * tick  # upper edge of each tick's interval
    upper = np.array([cdf(x) for x in edges])
    lower = np.concatenate(([cdf((k_lo - 0.5) * tick) if k_lo > 0 else 0.0], upper[:-1]))
    mass = np.clip(upper - lower, 0.0, None)
    p = np.zeros(k_hi + 1)
    p[k_lo:k_hi + 1] = mass
    if at_least_one and len(p) > 1:
        p[1] += p[0]
        p[0] = 0.0
    total = p.sum()
    if total <= 0:  # everything below zero: a duration of (at least) one tick
        return point(1 if at_least_one else 0)
    return trim(p / total, tail)


def _rounded(value: float, tick: float, at_least_one: bool) -> int:
    value = max(0.0, value)
    if at_least_one:
        return timing_ticks(value, tick)
    return int(round(value / tick))


def trim(p: np.ndarray, tail: float = TAIL) -> np.ndarray:
    """Cut at most ``tail`` of mass from the upper end (and ``tail`` from the lower), renormalise."""
    p = np.asarray(p, dtype=float)
    p = np.where(p < 0, 0.0, p)
    total = p.sum()
    if total <= 0:
        raise ValueError("a pmf without mass")
    p = p / total
    if tail > 0 and len(p) > 1:
        # the largest upper cut whose mass is below tail/2, then the same from below
        upper = np.cumsum(p[::-1])[::-1]  # upper[k] = P(X >= k)
        keep_hi = len(p) - 1
        while keep_hi > 0 and upper[keep_hi] <= tail / 2:
            keep_hi -= 1
        lower = np.cumsum(p)  # lower[k] = P(X <= k)
        keep_lo = 0
        while keep_lo < keep_hi and lower[keep_lo] <= tail / 2:
            keep_lo += 1
        p = p.copy()
        p[:keep_lo] = 0.0
        p = p[:keep_hi + 1]
        p = p / p.sum()
    # exact zeros for negligible noise, so supports (and hence states) stay small
    p[p < 1e-300] = 0.0
    return p


def shift(p: np.ndarray, k: int) -> np.ndarray:
    """``X + k`` for a constant ``k >= 0`` ticks (carrying a component in a move job)."""
    if k <= 0:
        return p
    return np.concatenate((np.zeros(k), p))


def with_minor(attempt: np.ndarray, probability: float, delay: np.ndarray, tail: float = TAIL) -> np.ndarray:
    """``(1 - q) A + q (A * L)``: a minor failure adds its delay with probability ``q``."""
    if probability <= 0:
        return attempt
    delayed = np.convolve(attempt, delay)
    out = np.zeros(len(delayed))
    out[:len(attempt)] += (1.0 - probability) * attempt
    out += probability * delayed
    return trim(out, tail)


def compound(attempt: np.ndarray, probability: float, tail: float = TAIL) -> np.ndarray:
    """Total time of attempts repeated while a major failure (probability ``p``) strikes:
    ``sum_n (1 - p) p^(n-1) A^(*n)``, summed until ``p^n`` is below ``tail``."""
    if probability <= 0:
        return attempt
    if probability >= 1:
        raise ValueError("a major-failure probability of 1 never completes")
    if attempt[0] > 0 and len(attempt) == 1:  # zero-time attempts: restarting costs nothing
        return attempt
    total = (1.0 - probability) * attempt
    term = attempt
    weight = 1.0 - probability
    n = 1
    while probability ** n > tail / 4 and n < 10_000:
        term = np.convolve(term, attempt)
        weight *= probability
        n += 1
        grown = np.zeros(len(term))
        grown[:len(total)] = total
        total = grown + weight * term
    return trim(total, tail)


def maximum(pmfs: list[np.ndarray]) -> np.ndarray:
    """The pmf of the maximum of independent variables: the product of their CDFs."""
    if not pmfs:
        return point(0)
    n = max(len(p) for p in pmfs)
    cdf = np.ones(n)
    for p in pmfs:
        c = np.cumsum(np.concatenate((p, np.zeros(n - len(p)))))
        cdf *= np.minimum(c, 1.0)
    out = np.diff(np.concatenate(([0.0], cdf)))
    out[out < 0] = 0.0
    return out / out.sum()


def mean(p: np.ndarray) -> float:
    return float(np.dot(np.arange(len(p)), p))


def support(p: np.ndarray) -> np.ndarray:
    return np.nonzero(p > 0)[0]
