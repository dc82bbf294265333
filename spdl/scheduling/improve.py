"""Local search over dispatch decisions: a stronger warm start for CP-SAT.

A solution is a job order (consistent with precedence) and, per job, a choice of
plan and robots; decoding it with the list scheduler of :mod:`spdl.scheduling.dispatch`
(each job as early as its predecessors and its robots, after travel, allow)
gives a schedule. Simulated annealing moves one job at a time — to another
position within its precedence window, to other robots, or both — preferring
jobs of the robot that finishes last. Continuity, deadlines and energy budgets
are kept by rejecting (continuity) or penalising (deadlines, energy) moves.
"""

from __future__ import annotations

import itertools
import math
import random
import time

from spdl import ir
from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_keys
from spdl.semantics.timing import Timing
from spdl.structure import eligible_robots, precedence_graph

MAX_OPTIONS = 200
PENALTY = 1_000_000


class _Problem:
    def __init__(self, model: ir.Model, timing: Timing):
        self.m, self.timing = model, timing
        state = model.state.robots
        done = set(model.state.jobs_done)
        self.jobs = [j for j in model.jobs if j.name not in done]
        self.index = {j.name: i for i, j in enumerate(self.jobs)}
        self.robots = [r for r in model.robots if state.get(r.name, ir.RobotState()).available]
        rid = {r.name: i for i, r in enumerate(self.robots)}
        self.options: list[list[tuple[ir.Plan, tuple[int, ...], int]]] = []
        for job in self.jobs:
            opts = []
            for plan in job.plans:
                per = [[rid[r] for r in eligible_robots(model, job, op, self.robots)] for op in plan.operations]
                for combo in itertools.islice(itertools.product(*per), MAX_OPTIONS * 10):
                    if len(set(combo)) == len(combo):
                        names = [self.robots[r].name for r in combo]
                        opts.append((plan, combo, timing.plan_duration(job, plan, names)))
                    if len(opts) >= MAX_OPTIONS:
                        break
            self.options.append(opts)
        graph = precedence_graph(model)
        self.preds = [[self.index[p] for p in graph.predecessors(j.name) if p in self.index] for j in self.jobs]
        self.succs = [[self.index[s] for s in graph.successors(j.name) if s in self.index] for j in self.jobs]
        self.release = [timing.ticks(j.release) for j in self.jobs]
        self.deadline = [None if j.deadline is None else int(math.floor(j.deadline / timing.tick + 1e-9)) for j in self.jobs]
        self.free0 = [timing.ticks(state.get(r.name, ir.RobotState()).busy_until) for r in self.robots]
        loc0 = [state[r.name].location if r.name in state and state[r.name].location else r.location for r in self.robots]
        self.start_travel = [[timing.travel(r.name, loc0[k], j.start) for j in self.jobs] for k, r in enumerate(self.robots)]
        self.travel = [[[timing.travel(r.name, a.end, b.start) for b in self.jobs] for a in self.jobs] for r in self.robots]
        self.continuity = [(self.index[c.source], self.index[c.target], c.operation) for c in model.continuity
                           if c.source in self.index and c.target in self.index]
        self.capacity = []
        for r in self.robots:
            rs = state.get(r.name)
            self.capacity.append(rs.energy if rs is not None and rs.energy is not None else r.energy_capacity)
        self.uses_energy = any(c is not None for c in self.capacity)
        self.loc0 = loc0
        criteria = model.objective
        self.criterion = criteria[0] if criteria else "makespan"

    def decode(self, order: list[int], choice: list[int]):
        n_r = len(self.robots)
        free, last = list(self.free0), [-1] * n_r
        start, end = [0] * len(self.jobs), [0] * len(self.jobs)
        travel_total = 0
        nxt: dict[tuple[int, int], int] = {}
        for j in order:
            _, robots, duration = self.options[j][choice[j]]
            s = self.release[j]
            for p in self.preds[j]:
                if end[p] > s:
                    s = end[p]
            for r in robots:
                t = self.start_travel[r][j] if last[r] < 0 else self.travel[r][last[r]][j]
                if free[r] + t > s:
                    s = free[r] + t
            e = s + duration
            start[j], end[j] = s, e
            for r in robots:
                travel_total += self.start_travel[r][j] if last[r] < 0 else self.travel[r][last[r]][j]
                if last[r] >= 0:
                    nxt[(r, last[r])] = j
                free[r], last[r] = e, j
        penalty = 0
        for j, d in enumerate(self.deadline):
            if d is not None and end[j] > d:
                penalty += end[j] - d
        for a, b, op in self.continuity:
            plan_a, robots_a, _ = self.options[a][choice[a]]
            plan_b, robots_b, _ = self.options[b][choice[b]]
            holders = [r for o, r in zip(plan_a.operations, robots_a, strict=True) if o.operation == op]
            takers = {r for o, r in zip(plan_b.operations, robots_b, strict=True) if o.operation == op}
            for r in holders:
                if r not in takers or nxt.get((r, a)) != b:
                    penalty += PENALTY
        if self.uses_energy:
            penalty += self._energy_excess(order, choice)
        makespan = max(end, default=0)
        if self.criterion == "weighted_completion":
            primary = sum(j.weight * e for j, e in zip(self.jobs, end, strict=True))
        elif self.criterion == "travel":
            primary = travel_total
        else:
            primary = makespan
        return (penalty, primary, sum(end)), start, end

    def _energy_excess(self, order, choice) -> float:
        used = [0.0] * len(self.robots)
        where = list(self.loc0)
        for j in order:
            plan, robots, _ = self.options[j][choice[j]]
            job = self.jobs[j]
            for op, r in zip(plan.operations, robots, strict=True):
                robot = self.robots[r]
                used[r] += robot.ability(op.operation).energy
                used[r] += robot.travel_energy * max(0.0, self.m.distance(where[r], job.start) - robot.reach)
                if job.end is not None:
                    where[r] = job.end
        return sum(PENALTY * max(0.0, u - c) for u, c in zip(used, self.capacity, strict=True) if c is not None)


def improve(model: ir.Model, schedule: Schedule, seconds: float = 2.0, seed: int = 0,
            timing: Timing | None = None) -> Schedule:
    """A schedule at least as good as ``schedule`` (same model), by local search for ``seconds``."""
    timing = timing or Timing(model, schedule.duration, schedule.tick)
    problem = _Problem(model, timing)
    if len(problem.jobs) < 2 or any(not o for o in problem.options):
        return schedule
    order, choice = _initial(problem, schedule)
    initial_cost, _, _ = problem.decode(order, choice)
    rng = random.Random(seed)
    cost, _, _ = problem.decode(order, choice)
    best = (cost, order[:], choice[:])
    durations = [o[2] for opts in problem.options for o in opts] or [1]
    scale = max(1.0, sum(durations) / len(durations))
    started = time.perf_counter()
    n = len(problem.jobs)
    while True:
        elapsed = time.perf_counter() - started
        if elapsed >= seconds:
            break
        temperature = 0.3 * scale * (1 - elapsed / seconds) + 0.01
        _, _, end = problem.decode(order, choice)
        j = _pick_job(problem, order, choice, end, rng)
        position = order.index(j)
        base = order[:position] + order[position + 1:]
        where = {job: i for i, job in enumerate(base)}
        low = max((where[p] + 1 for p in problem.preds[j]), default=0)
        high = min((where[s] for s in problem.succs[j]), default=len(base))
        new_choice = choice
        if rng.random() < 0.5 and len(problem.options[j]) > 1:
            new_choice = choice[:]
            new_choice[j] = rng.randrange(len(problem.options[j]))
        if low > high:
            continue
        insert = rng.randint(low, high)
        new_order = base[:insert] + [j] + base[insert:]
        new_cost, _, _ = problem.decode(new_order, new_choice)
        delta = (new_cost[0] - cost[0]) * PENALTY + (new_cost[1] - cost[1]) + 0.01 * (new_cost[2] - cost[2]) / n
        if delta <= 0 or rng.random() < math.exp(-delta / temperature):
            order, choice, cost = new_order, new_choice, new_cost
            if cost < best[0]:
                best = (cost, order[:], choice[:])
    (penalty, _, _), order, choice = best
    _, start, end = problem.decode(order, choice)
    entries = []
    for j, job in enumerate(problem.jobs):
        plan, robots, _ = problem.options[j][choice[j]]
        keys = operation_keys([op.operation for op in plan.operations])
        entries.append(ScheduledJob(job=job.name, plan=plan.name, start=timing.time(start[j]), end=timing.time(end[j]),
                                    robots={k: problem.robots[r].name for k, r in zip(keys, robots, strict=True)}))
    entries.sort(key=lambda e: (e.start, e.job))
    makespan = max((e.end for e in entries), default=0.0)
    improved = Schedule(status="heuristic", objective=makespan, makespan=makespan, tick=timing.tick, jobs=entries,
                        method=(schedule.method or "heuristic") + "+ls", duration=timing.statistic)
    return improved if best[0] <= initial_cost else schedule


def _initial(problem: _Problem, schedule: Schedule) -> tuple[list[int], list[int]]:
    """The order (by start) and the option choices that reproduce ``schedule``."""
    by_job = schedule.by_job()
    order = sorted(range(len(problem.jobs)), key=lambda j: (by_job[problem.jobs[j].name].start, j))
    rid = {r.name: i for i, r in enumerate(problem.robots)}
    choice = []
    for j, job in enumerate(problem.jobs):
        entry = by_job[job.name]
        pick = 0
        for k, (plan, robots, _) in enumerate(problem.options[j]):
            keys = operation_keys([op.operation for op in plan.operations])
            if plan.name == entry.plan and tuple(rid.get(entry.robots[key], -1) for key in keys) == robots:
                pick = k
                break
        choice.append(pick)
    return order, choice


def _pick_job(problem: _Problem, order, choice, end, rng: random.Random) -> int:
    """Mostly a job of the robot that finishes last (the critical one)."""
    if rng.random() < 0.5:
        finish = [0] * len(problem.robots)
        for j in order:
            for r in problem.options[j][choice[j]][1]:
                finish[r] = max(finish[r], end[j])
        critical = max(range(len(finish)), key=finish.__getitem__)
        jobs = [j for j in order if critical in problem.options[j][choice[j]][1]]
        if jobs:
            return rng.choice(jobs)
    return rng.randrange(len(problem.jobs))
