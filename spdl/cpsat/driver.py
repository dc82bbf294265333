"""The one CP-SAT driver: a compiled model's solver parameters, the solution callback and the progress it
reports, the solve itself, and its solution read back as schedule entries. ``spdl solve``
(:mod:`spdl.cpsat.search`), ``explain`` (:mod:`spdl.cpsat.conflicts`) and the replanner
(:mod:`spdl.execution.plan`) all solve through :class:`Driver`."""

from __future__ import annotations

import threading
from typing import overload

from ortools.sat.python import cp_model

from spdl.cpsat.objective import scale
from spdl.cpsat.options import Budget, Options, Progress
from spdl.cpsat.variables import Compiled
from spdl.scheduling.schedule import Schedule, ScheduledCharge, ScheduledJob, operation_keys

#: (a status of ``None``, no solve run, spells itself)
STATUS: dict[cp_model.CpSolverStatus | None, str] = {
    cp_model.OPTIMAL: "optimal",
    cp_model.FEASIBLE: "feasible",
    cp_model.INFEASIBLE: "infeasible",
    cp_model.MODEL_INVALID: "invalid",
    cp_model.UNKNOWN: "unknown",
}


class Tracker:
    """Best, bound, phase and time to best of one solve; reports to ``on_progress`` and ``on_solution``."""

    def __init__(self, options: Options, budget: Budget):
        self.options, self.budget = options, budget
        self.best: float | None = None
        self.bound: float | None = None
        self.best_at: float | None = None
        self.phase = "compile"
        self.lock = threading.Lock()

    def _emit(self) -> None:
        if self.options.on_progress is not None:
            self.options.on_progress(Progress(self.budget.elapsed(), self.best, self.bound, self.phase))

    def enter(self, phase: str) -> None:
        with self.lock:
            self.phase = phase
            self._emit()

    def solution(self, value: float) -> None:
        with self.lock:
            if self.best is not None and value >= self.best - 1e-9:
                return
            self.best, self.best_at = value, self.budget.elapsed()
            self._emit()
            if self.options.on_solution is not None:
                self.options.on_solution(self.best_at, value)

    def bounded(self, value: float | None) -> None:
        with self.lock:
            if value is None or (self.bound is not None and value <= self.bound + 1e-9):
                return
            self.bound = value if self.best is None else min(value, self.best)
            self._emit()


class _Callback(cp_model.CpSolverSolutionCallback):
    def __init__(self, tracker: Tracker, scale: float):
        super().__init__()
        self.tracker, self.scale = tracker, scale

    def on_solution_callback(self) -> None:
        self.tracker.solution(self.objective_value * self.scale)
        self.tracker.bounded(self.best_objective_bound * self.scale)


def reserve(budget: Budget, jobs: int) -> float:
    """Seconds kept back at the end of a solve for reading, checking and writing the schedule."""
    return min(0.25 * budget.seconds, 0.05 + 0.02 * budget.seconds + 2e-4 * jobs)


class Driver:
    """Solves one compiled model: ``solver`` sets the parameters, ``run`` solves (reporting improvements to
    the tracker when asked), ``read`` maps the solution back."""

    def __init__(self, c: Compiled, options: Options, budget: Budget, tracker: Tracker | None = None):
        self.c, self.options, self.budget = c, options, budget
        self.tracker = tracker or Tracker(options, budget)

    def solver(self, seconds: float, workers: int | None = None, deterministic: float | None = None,
               tuned: bool = True) -> cp_model.CpSolver:
        """A solver of ``workers`` (default the options') for ``seconds`` of wall time; ``deterministic``: also
        a deterministic time limit (the same answer on every machine). ``tuned``: the options' seed and, where
        a robot's jobs form a circuit, no probing (it costs seconds on circuits and rarely pays there; without
        circuits CP-SAT's own probing proves MSLIB's instances sooner); untuned keeps CP-SAT's own (explain)."""
        solver = cp_model.CpSolver()
        solver.parameters.num_workers = workers or self.options.workers
        if tuned:
            solver.parameters.random_seed = self.options.seed
            if self.c.arcs:
                solver.parameters.cp_model_probing_level = 0
        if deterministic is not None:
            solver.parameters.max_deterministic_time = deterministic
        solver.parameters.max_time_in_seconds = max(0.01, seconds)
        return solver

    def minimize(self, criterion: str) -> None:
        self.c.cp.minimize(self.c.objectives[criterion])

    def run(self, solver: cp_model.CpSolver, report: str | None = None) -> cp_model.CpSolverStatus:
        """Solve; ``report``: the criterion being minimised, whose improvements and bounds go to the tracker."""
        callback = _Callback(self.tracker, scale(report, self.c.timing.tick)) if report is not None else None
        return solver.solve(self.c.cp, callback)

    def read(self, solver: cp_model.CpSolver) -> dict:
        """The solution's entries, makespan and every variable's value (the hints of the next stage)."""
        c = self.c
        entries = solution_jobs(c, solver)
        hints = []
        for var in list(c.start.values()) + list(c.end.values()) + list(c.dur.values()) + [c.makespan]:
            hints.append((var, solver.value(var)))
        for var in list(c.plan_var.values()) + list(c.assign.values()):
            hints.append((var, solver.boolean_value(var)))
        # the new rules' variables (each O(jobs)): windows, holdings, setups, lead-ins, stock takes, due dates
        extra = [w for ws in c.windows.values() for w, _, _ in ws] + list(c.holding.values()) + list(c.late.values())
        extra += list(c.does.values()) + list(c.both.values())
        extra += [v for lead in c.lead_in.values() for v in lead] + list(c.taken_for.values()) + list(c.tardy.values())
        extra += [c.max_tardy] if c.max_tardy is not None else []
        for visits in c.visits.values():  # the visits to chargers: where, when, the tool, the levels
            extra += list(visits.levels.values()) + list(visits.both.values())
            for slot in visits.slots:
                extra += [slot.start, slot.dur, slot.end, slot.used, slot.arrive, slot.level, *slot.at.values(),
                          *slot.tool.values(), *(slot.lead or ())]
        hints += [(var, solver.value(var)) for var in extra]
        return {"jobs": entries, "charges": solution_charges(c, solver),
                "makespan": max((e.end for e in entries), default=0.0), "hints": hints}

    @overload
    def schedule(self, solution: dict, status: str = ..., objective: float | None = ...) -> Schedule: ...
    @overload
    def schedule(self, solution: None, status: str = ..., objective: float | None = ...) -> None: ...

    def schedule(self, solution: dict | None, status: str = "feasible", objective: float | None = None) -> Schedule | None:
        """A solution read by :meth:`read` as a schedule (``objective``: none, when the search's last step sets it)."""
        if solution is None:
            return None
        return Schedule(status=status, objective=objective, makespan=solution["makespan"], tick=self.c.timing.tick,
                        jobs=solution["jobs"], charges=solution.get("charges", []), method="cpsat",
                        duration=self.options.duration)


def solution_jobs(c: Compiled, solver: cp_model.CpSolver) -> list[ScheduledJob]:
    """The solver's solution as schedule entries (each job's plan, robots, start and end), by start."""
    timing = c.timing
    entries = []
    for job in c.jobs:
        plan = next(p for p in job.plans if solver.boolean_value(c.plan_var[(job.name, p.name)]))
        keys = operation_keys([op.operation for op in plan.operations])
        doers: dict[int, list[str]] = {}  # per position, or per group of alike positions at its first
        for (jn, pn, k, r), y in c.assign.items():
            if jn == job.name and pn == plan.name and solver.boolean_value(y):
                doers.setdefault(k, []).append(r)
        for ks in c.alike.get((job.name, plan.name), ()):
            for k, r in zip(ks, doers.pop(ks[0]), strict=True):
                doers[k] = [r]
        robots = {key: doers[k][0] for k, key in enumerate(keys)}
        s, e = solver.value(c.start[job.name]), solver.value(c.end[job.name])
        entries.append(ScheduledJob(job=job.name, plan=plan.name, start=timing.time(s), end=timing.time(e), robots=robots))
    entries.sort(key=lambda e: (e.start, e.job))
    return entries


def solution_charges(c: Compiled, solver: cp_model.CpSolver) -> list[ScheduledCharge]:
    """The robots' visits to chargers in the solution, by start (then robot)."""
    timing = c.timing
    charges = []
    for visits in c.visits.values():
        names = {ch.index: ch.name for ch in visits.chargers}
        for slot in visits.slots:
            if not solver.boolean_value(slot.used):
                continue
            charger = next(names[ci] for ci, lit in slot.at.items() if solver.boolean_value(lit))
            s, e = solver.value(slot.start), solver.value(slot.end)
            charges.append(ScheduledCharge(robot=visits.name, charger=charger, start=timing.time(s), end=timing.time(e)))
    charges.sort(key=lambda ch: (ch.start, ch.end, ch.robot))
    return charges
