"""Baseline dispatching policies: the paper's greedy, earliest completion time, random.

All three are list schedulers over the same discretised semantics as CP-SAT
(:mod:`spdl.semantics.timing`): repeatedly pick a ready job (its predecessors are
scheduled), a plan and distinct robots, and start it as early as the robots
(after travel), its predecessors and its release allow. They differ only in the
choice:

* ``greedy`` — the paper's: the first ready job in model order, with the
  fastest capable robots (shortest processing time), ignoring where robots are;
* ``ect`` — over every ready job, plan and assignment, the one that completes
  earliest, travel and waiting included;
* ``random`` — a random ready job, plan and assignment (seeded).

Continuity is honoured: a robot that does ``op`` in the source job of a
continuity arc is reserved for its target and does it next.

``window`` limits what a policy sees to the first ``window`` unscheduled jobs
in arrival (model) order, as in the paper's experiment (3 visible jobs); by
default it sees every job (offline, full knowledge).
"""

from __future__ import annotations

import itertools
import random as _random
from collections.abc import Iterator
from dataclasses import dataclass

from spdl import ir
from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_keys
from spdl.semantics.timing import Timing
from spdl.structure import eligible_robots, precedence_graph

METHODS = ("greedy", "ect", "random")
#: assignments enumerated per plan before falling back to a per-operation choice
MAX_ASSIGNMENTS = 2000


class DispatchError(RuntimeError):
    """The policy reached a state where no ready job can be staffed (e.g. robots down)."""


@dataclass
class Candidate:
    job: ir.Job
    plan: ir.Plan
    robots: tuple[str, ...]
    start: int
    end: int
    duration: int


class Dispatcher:
    def __init__(self, model: ir.Model, timing: Timing | None = None, method: str = "ect", seed: int | None = 0,
                 window: int | None = None):
        if method not in METHODS:
            raise ValueError(f"unknown dispatch method {method!r}; use one of {', '.join(METHODS)}")
        self.m = model
        self.timing = timing or Timing(model)
        self.method = method
        if window is not None and window < 1:
            raise ValueError("the visible window must hold at least one job")
        self.window = window
        self.rng = _random.Random(seed)
        self.graph = precedence_graph(model)
        state = model.state.robots
        self.robots = [r for r in model.robots if state.get(r.name, ir.RobotState()).available]
        self.free = {r.name: self.timing.ticks(state.get(r.name, ir.RobotState()).busy_until) for r in self.robots}
        self.where = {r.name: (state[r.name].location if r.name in state and state[r.name].location else r.location)
                      for r in self.robots}
        self.energy = {r.name: 0.0 for r in self.robots}
        self.capacity = {r.name: (state[r.name].energy if r.name in state and state[r.name].energy is not None
                                  else r.energy_capacity) for r in self.robots}
        self.reserved: dict[str, tuple[str, str]] = {}  # robot → (job, operation) it must do next
        self.continuity = {}
        for c in model.continuity:
            self.continuity.setdefault(c.source, []).append(c)
        self.order = {j.name: i for i, j in enumerate(model.jobs)}
        self._carrier_cache: dict = {}

    # ------------------------------------------------------------------
    def run(self) -> Schedule:
        done = set(self.m.state.jobs_done)
        pending = [j for j in self.m.jobs if j.name not in done]
        ends: dict[str, int] = {}
        entries: list[ScheduledJob] = []
        remaining = {j.name: j for j in pending}
        while remaining:
            visible = list(remaining.values())[: self.window] if self.window else remaining.values()
            ready = [j for j in visible if all(p in ends or p in done for p in self.graph.predecessors(j.name))]
            choice = self._choose(ready, ends)
            if choice is None:
                names = ", ".join(sorted(j.name for j in ready)[:5]) or "none"
                raise DispatchError(f"{self.method}: no ready job can be staffed (ready: {names})")
            self._commit(choice)
            ends[choice.job.name] = choice.end
            del remaining[choice.job.name]
            keys = operation_keys([op.operation for op in choice.plan.operations])
            entries.append(ScheduledJob(job=choice.job.name, plan=choice.plan.name, start=self.timing.time(choice.start),
                                        end=self.timing.time(choice.end), robots=dict(zip(keys, choice.robots, strict=True))))
        makespan = max((e.end for e in entries), default=0.0)
        entries.sort(key=lambda e: (e.start, self.order[e.job]))
        return Schedule(status="heuristic", objective=makespan, makespan=makespan, tick=self.timing.tick, jobs=entries,
                        method=self.method, duration=self.timing.statistic)

    def _choose(self, ready: list[ir.Job], ends: dict[str, int]) -> Candidate | None:
        if self.method == "greedy":
            for job in sorted(ready, key=lambda j: self.order[j.name]):
                options = list(self._candidates(job, ends))
                if options:
                    return min(options, key=lambda c: (c.duration, c.start))
            return None
        if self.method == "ect":
            best = None
            for job in ready:
                for c in self._candidates(job, ends):
                    key = (c.end, c.duration, self.order[job.name])
                    if best is None or key < best[0]:
                        best = (key, c)
            return best[1] if best else None
        jobs = list(ready)
        self.rng.shuffle(jobs)
        for job in jobs:
            options = list(self._candidates(job, ends))
            if options:
                return self.rng.choice(options)
        return None

    def _candidates(self, job: ir.Job, ends: dict[str, int]) -> Iterator[Candidate]:
        ready_at = max([self.timing.ticks(job.release)] + [ends[p] for p in self.graph.predecessors(job.name) if p in ends])
        for plan in job.plans:
            for robots in self._assignments(job, plan):
                start = ready_at
                for robot in robots:
                    start = max(start, self.free[robot] + self.timing.travel(robot, self.where[robot], job.start))
                duration = self.timing.plan_duration(job, plan, list(robots))
                if not self._energy_ok(job, plan, robots):
                    continue
                yield Candidate(job, plan, robots, start, start + duration, duration)

    def _assignments(self, job: ir.Job, plan: ir.Plan) -> Iterator[tuple[str, ...]]:
        names = {r.name for r in self.robots}
        per_op = []
        for op in plan.operations:
            eligible = [r for r in eligible_robots(self.m, job, op, self.robots) if r in names]
            reserved_here = [r for r in eligible if self.reserved.get(r) == (job.name, op.operation)]
            eligible = reserved_here or [r for r in eligible if r not in self.reserved]
            for cont in self.continuity.get(job.name, []):
                if cont.operation == op.operation:  # whoever does it here must be allowed to carry on there
                    eligible = [r for r in eligible if r in self._carriers(cont)]
            if not eligible:
                return
            per_op.append(eligible)
        # a robot reserved for this job must be used for its operation
        must = {r for r, (j, _) in self.reserved.items() if j == job.name}
        count = 0
        for combo in itertools.product(*per_op):
            if len(set(combo)) != len(combo) or not must <= set(combo):
                continue
            yield combo
            count += 1
            if count >= MAX_ASSIGNMENTS:
                return

    def _carriers(self, cont) -> set[str]:
        key = (cont.target, cont.operation)
        if key not in self._carrier_cache:
            target = self.m.job(cont.target)
            self._carrier_cache[key] = {r for p in target.plans for o in p.operations if o.operation == cont.operation
                                         for r in eligible_robots(self.m, target, o, self.robots)}
        return self._carrier_cache[key]

    def _energy_ok(self, job: ir.Job, plan: ir.Plan, robots: tuple[str, ...]) -> bool:
        for op, name in zip(plan.operations, robots, strict=True):
            capacity = self.capacity[name]
            if capacity is None:
                continue
            robot = self.m.robot(name)
            need = robot.ability(op.operation).energy + robot.travel_energy * max(
                0.0, self.m.distance(self.where[name], job.start) - robot.reach)
            if self.energy[name] + need > capacity + 1e-9:
                return False
        return True

    def _commit(self, c: Candidate) -> None:
        for op, name in zip(c.plan.operations, c.robots, strict=True):
            robot = self.m.robot(name)
            self.energy[name] += robot.ability(op.operation).energy + robot.travel_energy * max(
                0.0, self.m.distance(self.where[name], c.job.start) - robot.reach)
            self.free[name] = c.end
            if c.job.end is not None:
                self.where[name] = c.job.end
            if self.reserved.get(name, (None,))[0] == c.job.name:
                del self.reserved[name]
        for cont in self.continuity.get(c.job.name, []):
            for op, name in zip(c.plan.operations, c.robots, strict=True):
                if op.operation == cont.operation:
                    self.reserved[name] = (cont.target, cont.operation)


def dispatch(model: ir.Model, method: str = "ect", timing: Timing | None = None, seed: int | None = 0,
             window: int | None = None) -> Schedule:
    """A schedule from one of the baseline policies; raises :class:`DispatchError` if it gets stuck."""
    return Dispatcher(model, timing, method, seed, window).run()
