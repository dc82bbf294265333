"""Stage 2: how a running job progresses, tick by tick (the hazard form).

A running job carries a *progress*: a tuple with one entry per component —
the elapsed ticks of the component's current attempt (negative while a move
job still carries its component there), or :data:`FIN` once it has finished.
The job is done when every component has finished.

* ``restarts="fold"`` (the default): one component, whose pmf is the whole
  job's duration (the maximum over its operations, each with its minor
  failures and its geometric number of restarts folded in). Only the job's
  completion is observed, which is what the shared semantics release: the
  robots of a plan are released together.
* ``restarts="loop"``: a job with a major-failure probability gets one
  component per operation, each with its *attempt* pmf and its restart
  probability; a finished attempt restarts with probability ``p`` (its elapsed
  ticks go back to 0), so the MDP has cycles and is solved by value iteration.
  The restarts are then observed (a state after a failure is a state of its own).

From elapsed ``e`` a component's next possible event is the least ``k >= 1``
with ``A[e + k] > 0``; it completes then with probability ``A[e+k] / S(e)``
(``S(e) = P(A > e)``, the hazard of the attempt given ``e`` ticks without
completion), else it continues to ``e + k`` with probability ``S(e+k) / S(e)``.
Advancing time by fewer ticks than the next event changes nothing but ``e``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product

import numpy as np

#: a finished component
FIN = -(1 << 30)
#: the job is done
DONE = "done"


@dataclass
class Component:
    #: pmf of one attempt (ticks)
    pmf: np.ndarray
    #: probability that a finished attempt restarts
    restart: float = 0.0
    #: ticks before the first attempt (carrying a component), not repeated by restarts
    carry: int = 0
    survival: np.ndarray = field(init=False, repr=False)
    nxt: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = self.pmf
        # survival[i] = P(A > i - 1 - carry)... indexed by e + carry + 1 so e = -carry - 1 .. len - 1
        tail = np.concatenate((np.cumsum(p[::-1])[::-1], [0.0]))  # tail[x] = P(A >= x)
        self._tail = tail
        # next event from e (e in [-carry, len(p) - 1]): least k >= 1 with p[e + k] > 0
        n = len(p)
        nxt = np.full(n + self.carry, -1, dtype=np.int64)
        following = -1  # least x > current with p[x] > 0
        for x in range(n - 1, -self.carry - 1, -1):
            nxt[x + self.carry] = following - x if following >= 0 else -1
            if x >= 0 and p[x] > 0:
                following = x
        self.nxt = nxt
        # the same numbers as Python floats and ints (exactly the float64s): they are read one at a time, and a
        # numpy scalar costs several times a list item
        self._pmf, self._tail_list, self._nxt = p.tolist(), tail.tolist(), nxt.tolist()
        self._zero = self.carry == 0 and bool(p[0] >= 1.0)

    @property
    def zero(self) -> bool:
        """Finishes the moment it starts."""
        return self._zero

    def start(self) -> int:
        return FIN if self._zero else -self.carry

    def next_event(self, e: int) -> int:
        if e == FIN:
            return -1
        return self._nxt[e + self.carry]

    def survive(self, e: int) -> float:
        """``P(A > e)``."""
        if e < 0:
            return 1.0
        tail = self._tail_list
        return tail[e + 1] if e + 1 < len(tail) else 0.0

    def advance(self, e: int, k: int) -> list[tuple[float, int]]:
        if e == FIN:
            return [(1.0, FIN)]
        if self.next_event(e) != k:
            return [(1.0, e + k)]
        e2 = e + k
        before = self.survive(e)
        done = self._pmf[e2] / before
        after = self.survive(e2) / before
        out = []
        if self.restart > 0:
            out.append((done * (1.0 - self.restart), FIN))
            out.append((done * self.restart, 0))
        else:
            out.append((done, FIN))
        if after > 0:
            out.append((after, e2))
        return out


@dataclass
class Kernel:
    """The progress dynamics of one (job, plan, robots) assignment."""

    components: list[Component]

    def __post_init__(self) -> None:
        # asked at every start of the job (and by the simulator): computed once
        self._zero = all(c.zero for c in self.components)
        self._start = tuple(c.start() for c in self.components)

    @property
    def zero(self) -> bool:
        return self._zero

    @property
    def cyclic(self) -> bool:
        return any(c.restart > 0 for c in self.components)

    def start(self) -> tuple[int, ...]:
        return self._start

    def next_event(self, progress: tuple[int, ...]) -> int:
        """Ticks to the next tick where this job may complete or restart (-1: never)."""
        best = -1
        for c, e in zip(self.components, progress, strict=True):
            k = c.next_event(e)
            if k > 0 and (best < 0 or k < best):
                best = k
        return best

    def advance(self, progress: tuple[int, ...], k: int) -> list[tuple[float, tuple[int, ...] | str]]:
        """The distribution of the progress ``k`` ticks later (``k`` at most :meth:`next_event`)."""
        parts = [c.advance(e, k) for c, e in zip(self.components, progress, strict=True)]
        if all(len(p) == 1 for p in parts):
            new = tuple(p[0][1] for p in parts)
            return [(1.0, DONE if all(x == FIN for x in new) else new)]
        out = []
        for combo in product(*parts):
            prob = 1.0
            for q, _ in combo:
                prob *= q
            if prob <= 0:
                continue
            new = tuple(x for _, x in combo)
            out.append((prob, DONE if all(x == FIN for x in new) else new))
        return out
