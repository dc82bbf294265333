"""Plans for execution: following a schedule on the simulator, its left-justified times, and CP-SAT
solves that give the same answer on every machine.

* :class:`PlanFollower` — a schedule's plans and robots, each robot's jobs in the schedule's order,
  committed *lazily* under the simulator's ``commit="early"``: a job is committed when it is the next
  job of each of its robots, it is visible (its predecessors are assigned) and at least one of its
  robots is free (a robot-free job: when it is visible and startable). Robots still busy set off when their current job ends, exactly as if the job had
  been committed at once (CP-SAT's semantics; a deterministic replay ends where CP-SAT said), but
  little is committed ahead, so a replan can still move most jobs. The schedule's charges are the
  simulator's to follow (:func:`~spdl.scheduling.follow.planned_charges`, given to it at :meth:`Simulator.load`
  or :meth:`Simulator.follow_charges`: the caller's, since a charge may be due before any job).
* :func:`left_justify` — the plan run on a deterministic simulator of the model: every job's planned
  start and end in ticks (a CP-SAT schedule may leave slack; executed, it would end "early" and look
  like a deviation), and a :class:`Schedule` that verifies (the warm start of the next replan), its
  charges included; where the plan's robots would run dry with no charge planned, the charging rule
  sends them (:meth:`Simulator.rescue_charge`).
* :func:`plan` — CP-SAT on one criterion (the makespan) with one worker and a *deterministic* time
  limit (``max_deterministic_time``), warm-started from a hint (for the initial plan, first improved by
  a step-counted routes search): the same model, hint and seed give the same schedule whatever the
  machine's load, so results do not depend on the executor. Wall time is capped as a safeguard (at
  ``WALL_FACTOR`` times the budget plus a second).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from spdl import ir
from spdl.scheduling.follow import ScheduleOrder, planned_charges
from spdl.scheduling.rules import ECTRule
from spdl.scheduling.schedule import Schedule, ScheduledCharge
from spdl.scheduling.verify import verify
from spdl.semantics.simulator import Simulator

#: the wall-time cap of a solve, as a multiple of its deterministic budget (plus one second)
WALL_FACTOR = 4.0


class PlanFollower:
    """Follow ``schedule`` on a simulator whose jobs carry its job names (see the module docstring)."""

    def __init__(self, sim: Simulator, schedule: Schedule):
        self.sim = sim
        self.schedule = schedule
        self.follow = ScheduleOrder(sim, schedule, skip_assigned=True)
        self.option = self.follow.option
        #: jobs of the schedule this simulator's jobs could not follow (another model's, or beyond the options)
        self.unmatched = self.follow.unmatched

    def choose(self) -> tuple[int, int] | None:
        """The next job to commit now and its option index, or ``None`` (wait for the next event)."""
        sim = self.sim
        assigned = sim.assigned
        follow = self.follow
        follow.advance(sim)
        visible = set(sim.visible)
        now = sim.now
        for j in follow.order:
            if assigned[j] is not None or j not in visible:
                continue
            k = self.option[j]
            o = sim.jobs[j].options[k]
            if not follow.is_next(j, o.robots):
                continue
            if o.robots and not any(sim.free_at[r] <= now for r in o.robots):
                continue  # lazily: when the first of its robots is free (the others set off when they are)
            if sim.startable(j, o):
                return j, k
        return None


class PlanBroken(RuntimeError):
    """A plan that cannot be followed to the end on a deterministic simulator (a bug, or another model's plan)."""


@dataclass
class Justified:
    """A plan run on the deterministic simulator: planned ticks per job name, and the schedule."""

    start: dict[str, int]
    end: dict[str, int]
    schedule: Schedule
    makespan: int


#: what one :func:`follow_step` did: the plan's decision, one taken off it, nothing due before the next event
#: (its tick given), or nothing possible at all (why given)
PLANNED, OFF_PLAN, EVENT, STUCK = "planned", "off plan", "event", "stuck"


def follow_step(sim: Simulator, follower: PlanFollower, ect: ECTRule | None = None) -> tuple[str, int | str | None]:
    """One move of following a plan: the plan's next decision; when none is due and nothing will happen, a
    charge off the plan where its robots ran dry, else ``ect``'s choice among what can start (none: stuck);
    otherwise the next event's tick, for the caller to advance to (or stop before)."""
    choice = follower.choose()
    if choice is not None:
        sim.assign(choice[0], sim.jobs[choice[0]].options[choice[1]])
        return PLANNED, None
    nxt = sim.next_event()
    if nxt is not None:
        return EVENT, nxt
    if sim.rescue_charge():
        return OFF_PLAN, None
    fallback = None if ect is None else ect.choose(sim, lambda j, k: sim.startable(j, sim.jobs[j].options[k]),
                                                   sim.instance.max_options, False)
    if fallback is None:
        return STUCK, sim.deadlock_reason()
    sim.assign(fallback[0], sim.jobs[fallback[0]].options[fallback[1]])
    return OFF_PLAN, None


def left_justify(model: ir.Model, schedule: Schedule, statistic: str = "mean", travel: bool = True) -> Justified:
    """``schedule`` followed on a deterministic simulator of ``model`` (the statistic's durations)."""
    sim = Simulator(model, statistic, travel, commit="early")
    sim.load(sim.job_specs(model, {}), max(1, len(sim.instance.jobs)), np.random.default_rng(0),
             charges=planned_charges(sim.instance, schedule))
    follower = PlanFollower(sim, schedule)
    while not sim.finished:
        kind, value = follow_step(sim, follower)
        if kind == STUCK:
            raise PlanBroken(f"the plan cannot be followed: {value}")
        if kind == EVENT:
            sim.advance_to(value)  # type: ignore[arg-type]
    out = sim.schedule("replay").model_copy(update={"status": "heuristic", "duration": statistic,
                                                      "time": schedule.time})
    start = {sim.jobs[a.job].name: a.start for a in sim.log}
    end = {sim.jobs[a.job].name: a.end for a in sim.log}
    return Justified(start, end, out, sim.makespan())


def restrict(schedule: Schedule, jobs: set[str], charges: list[ScheduledCharge] | None = None) -> Schedule:
    """The entries of ``schedule`` for ``jobs`` only (the rest of a plan), with ``charges`` (default: none)."""
    return schedule.model_copy(update={"jobs": [e for e in schedule.jobs if e.job in jobs], "charges": charges or []})


def charges_left(sim: Simulator) -> list[ScheduledCharge]:
    """The charges of the plan ``sim`` follows that it has not committed yet, at their planned times."""
    tick = sim.tick
    return [ScheduledCharge(robot=sim.robots[r].name, charger=sim.instance.chargers[c.charger].name, start=c.start,
                            end=c.start + c.ticks * tick) for r, c in sim.planned_charges_left()]


@dataclass
class Planned:
    schedule: Schedule
    seconds: float
    #: "optimal", "feasible", or "hint" (CP-SAT found nothing better within its budget)
    status: str


def plan(model: ir.Model, statistic: str = "mean", budget: float = 1.0, seed: int = 0,
         hint: Schedule | None = None, route_steps: int = 0) -> Planned:
    """A schedule of ``model`` minimal in its first objective criterion, the makespan unless it says otherwise
    (CP-SAT, deterministic: see the module docstring),
    from ``hint`` when it verifies, else from the ECT list schedule; never worse than the warm start, and
    the warm start itself unless CP-SAT is strictly better (a replan keeps the current plan on a tie:
    another order of the same planned makespan is churn, and measured on the truss it was less robust).

    ``route_steps``: first improve the warm start with that many steps of the routes search (as
    ``spdl solve`` does beside CP-SAT, but counted in steps, so reproducible), then hint CP-SAT with it."""
    from ortools.sat.python import cp_model

    from spdl import cpsat
    from spdl.scheduling.routes import improve_routes
    from spdl.semantics.instance import Instance

    started = time.perf_counter()
    wall = WALL_FACTOR * budget + 1.0
    criterion = model.objective[0] if model.objective else "makespan"  # (the plan minimises the model's first)
    options = cpsat.Options(time_limit=wall, workers=1, seed=seed, duration=statistic, objective=[criterion],
                            improve_seconds=0.0, hint=hint)
    instance = Instance(model, statistic)
    compiled = cpsat.compile_model(model, options, instance=instance)
    warm = compiled.warm if compiled.warm is not None and not verify(model, compiled.warm) else None
    if not compiled.jobs:
        empty = Schedule(status="optimal", objective=0.0, makespan=0.0, tick=compiled.timing.tick, method="cpsat",
                         duration=statistic, time=0.0)
        return Planned(empty, time.perf_counter() - started, "optimal")
    if route_steps > 0 and warm is not None:
        routed = improve_routes(model, warm, wall, seed, instance=instance, steps=route_steps)
        if routed is not warm and not verify(model, routed):
            warm = routed.model_copy(update={"method": "cpsat"})
            compiled.cp.clear_hints()
            cpsat.hint(compiled, warm)
    driver = cpsat.Driver(compiled, options, cpsat.Budget(wall))
    driver.minimize(criterion)
    solver = driver.solver(wall, deterministic=budget)
    code = driver.run(solver)
    if code in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        schedule = _read(driver, solver)
        status = "optimal" if code == cp_model.OPTIMAL else "feasible"

        def value(s: Schedule) -> tuple[float, float]:
            return cpsat.objective_value(model, s, criterion, instance), s.makespan or 0.0

        if warm is None or value(schedule) < value(warm):
            return Planned(schedule, time.perf_counter() - started, status)
        if code == cp_model.OPTIMAL and value(schedule)[0] == value(warm)[0]:  # the warm start is optimal
            return Planned(warm.model_copy(update={"method": "cpsat"}), time.perf_counter() - started, status)
    if warm is None:
        from spdl.diagnostics import Diagnostic, SpdlError

        raise SpdlError([Diagnostic("E605", f"no schedule found within the replanning budget ({budget:g} s, "
                                            f"CP-SAT status {solver.status_name(code)})",
                                    help="raise --replan-time")])
    return Planned(warm.model_copy(update={"method": "cpsat"}), time.perf_counter() - started, "hint")


def _read(driver, solver) -> Schedule:
    """The solution as a schedule (every job's plan, robots, start and end), its makespan the objective."""
    solution = driver.read(solver)
    return driver.schedule(solution, objective=solution["makespan"])
