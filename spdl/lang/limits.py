"""Whether a model's times fit the integer backends' range, in ticks.

CP-SAT, the dispatchers and the exact MDP count time in whole ticks
(:mod:`spdl.semantics.timing`). A duration of ``1e300 s``, coordinates a
light-year apart or a ``tick = 1e-320 s`` make those integers overflow (or a
backend allocate petabytes) long after ``spdl check`` said the model was fine.
:func:`tick_range_problems` finds them at the source: every duration,
travel time, release and deadline, and an estimate of the horizon (the latest
release plus, per job, its longest operation and the longest travel), each in
ticks, against a limit. ``spdl check`` runs it with :data:`MAX_TICKS`
(2^40); a backend with a tighter range calls it with its own ``limit``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator

from spdl import ir
from spdl.diagnostics import Diagnostic, Severity, Span

#: ticks any time of a model may reach: far inside int64 (sums of them stay exact) and any float's 2^53
MAX_TICKS = 2**40
#: a horizon above this many ticks is a warning (W005): a time-indexed backend cannot enumerate it
FINE_TICKS = 2**31
CODE = "E207"


def tick_range_problems(model: ir.Model, limit: int = MAX_TICKS, statistic: str = "mean",
                        warn_above: int | None = FINE_TICKS) -> list[Diagnostic]:
    """Diagnostics for every time of ``model`` above ``limit`` ticks (E207), and a warning (W005)
    when the horizon estimate exceeds ``warn_above`` ticks; empty when everything fits."""
    return _Range(model, limit, statistic, warn_above).run()


class _Range:
    def __init__(self, model: ir.Model, limit: int, statistic: str, warn_above: int | None):
        self.m, self.limit, self.statistic, self.warn_above = model, limit, statistic, warn_above
        self.tick = model.tick
        self.unit = model.units.time
        self.out: list[Diagnostic] = []

    def ticks(self, value: float) -> float:
        """``value`` in ticks; infinite when it does not even fit a float."""
        try:
            t = abs(value) / self.tick
        except (ZeroDivisionError, OverflowError, TypeError):
            return math.inf
        return t if math.isfinite(t) else math.inf

    def span(self, *keys: tuple[str, ...]) -> Span | None:
        for key in keys:
            found = self.m.span_of(*key)
            if found is not None:
                return found
        return None

    def report(self, what: str, value: float, span: Span | None) -> None:
        ticks = self.ticks(value)
        size = f"{ticks:.3g} ticks" if math.isfinite(ticks) else "more ticks than a float holds"
        self.out.append(Diagnostic(
            CODE, f"{what} is {size} of {self.tick:g} {self.unit}; integer backends hold at most {self.limit:,}",
            span, notes=[f"the value: {_number(value)} {self.unit}"], help=self._help(ticks, self.limit / 1024),
        ))

    def _help(self, ticks: float, room: float) -> str:
        """A tick that brings ``ticks`` down to ``room``, when it does not swallow the shortest duration."""
        suggest = _nice(self.tick * ticks / room) if math.isfinite(ticks) else math.inf
        if math.isfinite(suggest) and suggest <= self.shortest:
            return f"use a larger tick (e.g. `tick = {suggest:g} {self.unit};` in the model block) or a smaller value"
        return "use a smaller value (no tick fits it beside the model's shorter times)"

    def _durations(self) -> Iterator[tuple[ir.Robot, ir.Ability, float]]:
        for robot in self.m.robots:
            for ability in robot.abilities:
                yield robot, ability, _expected(ability, self.statistic)

    # ------------------------------------------------------------------ checks
    def run(self) -> list[Diagnostic]:
        if not (self.tick > 0 and math.isfinite(self.tick)) or not math.isfinite(1.0 / self.tick):
            self.out.append(Diagnostic(CODE, f"the tick {self.tick:g} {self.unit} is too small to count time with",
                                       self.span(("model", "tick")), help=f"use a tick such as `tick = 1 {self.unit};`"))
            return self.out
        durations = list(self._durations())
        #: the shortest positive duration: a tick above it would round it to one tick
        self.shortest = min((exact for _, _, exact in durations if exact > 0), default=1e300)
        longest: dict[str, float] = {}
        for robot, ability, exact in durations:
            if self.ticks(exact) > self.limit:
                self.report(f"the duration of `{ability.operation}` by robot `{robot.name}`", exact,
                            self.span(("ability", robot.name, ability.operation), ("robot", robot.name)))
            longest[ability.operation] = max(longest.get(ability.operation, 0.0), exact)
        travel = self._travel()
        horizon = 0.0
        latest_release = 0.0
        biggest: tuple[float, str] | None = None
        for job in self.m.jobs:
            for key, value in (("release", job.release), ("deadline", job.deadline)):
                if value is not None and self.ticks(value) > self.limit:
                    self.report(f"the {key} of job `{job.name}`", value, self.span(("job", job.name, key), ("job", job.name)))
            latest_release = max(latest_release, job.release or 0.0)
            ops = [longest.get(op.operation, 0.0) for plan in job.plans for op in plan.operations]
            cost = max(ops, default=0.0) + travel * (2 if job.kind == "move" else 1)
            horizon += cost
            if biggest is None or cost > biggest[0]:
                biggest = (cost, job.name)
        horizon += latest_release
        if self.out:
            return self.out  # the horizon is large because of them
        if self.ticks(horizon) > self.limit and biggest is not None:
            self.report("the horizon estimate (the latest release plus, per job, its longest operation and travel)", horizon,
                        self.span(("model", "tick"), ("job", biggest[1])))
        elif self.warn_above is not None and self.ticks(horizon) > self.warn_above and biggest is not None:
            self.out.append(Diagnostic(
                "W005", f"the horizon estimate is {self.ticks(horizon):.3g} ticks of {self.tick:g} {self.unit}: "
                f"backends that step through time (the exact MDP) cannot enumerate it",
                self.span(("model", "tick"), ("job", biggest[1])), Severity.WARNING,
                notes=["the estimate: the latest release plus, per job, its longest operation and travel"],
                help=self._help(self.ticks(horizon), self.warn_above / 16)))
        return self.out

    def _travel(self) -> float:
        """The longest travel any robot may make, from the extent of every coordinate (reported when too long)."""
        extent, far = _extent(self.m)
        if not math.isfinite(extent):
            self.out.append(Diagnostic(CODE, "these coordinates are too far apart to compute a distance between them",
                                       far, help="use coordinates of a sensible size (in the model's distance unit)"))
            return 0.0
        longest = 0.0
        for robot in self.m.robots:
            if robot.speed is None or robot.speed <= 0:
                continue
            try:
                t = max(0.0, extent - robot.reach) / robot.speed
            except OverflowError:
                t = math.inf
            if self.ticks(t) > self.limit:
                self.report(f"the travel of robot `{robot.name}` across the model ({_number(extent)} "
                            f"{self.m.units.distance} at its speed)", t, self.span(("robot", robot.name, "speed"), ("robot", robot.name)))
                continue
            longest = max(longest, t)
        return longest


def _expected(ability: ir.Ability, statistic: str) -> float:
    """The duration integer backends plan with (as :class:`spdl.semantics.timing.Timing` computes it)."""
    try:
        exact = ability.duration.statistic(statistic)
        if ability.minor is not None:
            exact += ability.minor.probability * ability.minor.delay.statistic(statistic)
        if ability.major:
            exact /= 1.0 - ability.major
    except (ArithmeticError, ValueError):
        return math.inf
    return exact if math.isfinite(exact) else math.inf


def _extent(model: ir.Model) -> tuple[float, Span | None]:
    """The diagonal of the box holding every coordinate (or the longest distance override), and where
    the largest coordinate was written."""
    low: list[float] = []
    high: list[float] = []
    far: tuple[float, Span | None] = (-1.0, None)

    def add(coords: tuple[float, ...] | None, where: Callable[[], Span | None]) -> None:
        nonlocal far
        if not coords:
            return
        for i, c in enumerate(coords):
            if i >= len(low):
                low.append(0.0)
                high.append(0.0)
            low[i], high[i] = min(low[i], c), max(high[i], c)
            if abs(c) > far[0]:
                far = (abs(c), where())

    for p in model.points:
        add(p.location, functools.partial(model.span_of, "point", p.name, "at"))
    for c in model.components:
        for key, loc in (("start", c.start), ("goal", c.goal)):
            add(loc.coords if loc else None, functools.partial(model.span_of, "component", c.name, key))
    for j in model.joints:
        add(j.location.coords if j.location else None, functools.partial(model.span_of, "joint", j.name, "at"))
    for r in model.robots:
        add(r.location.coords if r.location else None, functools.partial(model.span_of, "robot", r.name, "at"))
    for job in model.jobs:
        for loc in (job.start, job.end):
            add(loc.coords if loc else None, functools.partial(model.span_of, "job", job.name))
    try:
        if model.metric == "manhattan":
            extent = math.fsum(h - lo for lo, h in zip(low, high, strict=True))
        else:
            extent = math.dist(low, high)
    except (OverflowError, ValueError):
        extent = math.inf
    overrides = [o.distance for o in model.distances]
    if overrides:
        extent = max(extent, max(overrides))
    return (extent if math.isfinite(extent) else math.inf), far[1]


def _nice(x: float) -> float:
    """``x`` rounded up to 1, 2 or 5 times a power of ten."""
    if not math.isfinite(x) or x <= 0:
        return math.inf
    power = 10.0 ** math.floor(math.log10(x))
    for step in (1, 2, 5, 10):
        if x <= step * power * (1 + 1e-12):
            return step * power
    return 10 * power


def _number(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "infinite"
