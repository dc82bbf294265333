"""CP-SAT backend: the IR as a CpModel, solved, mapped back to a :class:`Schedule`.

Encoding (docs/backends/cpsat.md has the full account):

* a job ``j`` has start ``S``, duration ``D`` and end ``E = S + D``; a boolean per
  plan, exactly one true; per (plan, operation, eligible robot) a boolean, exactly
  one robot per operation of the chosen plan, a robot at most once per plan;
* ``D`` is the maximum of the chosen operations' durations (``add_max_equality``):
  all robots of a plan start together and are released together;
* per robot an optional interval per job it may do, present iff it is assigned;
  no-overlap per robot, and where travel or continuity matter a circuit over the
  robot's jobs (plus its start node) whose arcs carry ``S_next >= E_prev + travel``;
* precedence ``S_b >= E_a``; continuity (A -> B, op): the robot doing ``op`` in A
  does it in B and the circuit arc A -> B is taken (nothing in between);
* release times, deadlines and energy budgets, each deadline/budget/continuity
  guarded by an assumption literal so an infeasible model is explained by the
  declarations in conflict;
* the redundant load bound ``sum of assigned durations <= |robots| * makespan``;
* a warm start from the earliest-completion-time dispatcher: every variable is
  hinted and, for a makespan objective where robots travel, its makespan is the horizon
  (without travel it is the safe sum of durations: CP-SAT proves job shops faster in those
  wider domains).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from ortools.sat.python import cp_model

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.scheduling.dispatch import DispatchError, dispatch
from spdl.scheduling.improve import improve
from spdl.scheduling.routes import improve_routes
from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_keys
from spdl.scheduling.verify import verify
from spdl.semantics.instance import Instance
from spdl.semantics.timing import Timing

ENERGY_SCALE = 1000
WEIGHT_SCALE = 1000
#: above this many jobs the warm-start ECT sees the first ECT_WINDOW jobs of the queue (it is quadratic)
WINDOW_ABOVE = 2000
ECT_WINDOW = 100
#: above this many jobs on a model with travel, no CP-SAT model is built: the routes search alone
#: (the per-robot circuits have a literal per ordered pair of jobs)
LEAN_ABOVE = 400


@dataclass
class Options:
    time_limit: float = 10.0
    workers: int = 2
    seed: int = 0
    duration: str = "mean"
    #: override the model's objective (a list of criteria, lexicographic)
    objective: list[str] | None = None
    warm_start: bool = True
    #: seconds of local search on the warm start (default: 20% of the time limit, 0.04 s per job, at most 2 s)
    improve_seconds: float | None = None
    #: called as ``on_solution(seconds, objective)`` for each improving solution
    on_solution: Callable[[float, float], None] | None = None
    #: called with a :class:`Progress` on every improvement, bound and phase change
    on_progress: Callable[[Progress], None] | None = None
    #: a schedule of this model to start from instead of the ECT dispatch (when it verifies), e.g. the rest
    #: of the current plan when replanning (spdl.execution)
    hint: Schedule | None = None


@dataclass
class Group:
    """A guarded constraint group: what to blame when the model is infeasible."""

    code: str
    message: str
    key: tuple
    help: str


@dataclass
class Compiled:
    model: ir.Model
    cp: cp_model.CpModel
    timing: Timing
    horizon: int
    jobs: list[ir.Job]
    start: dict = field(default_factory=dict)
    end: dict = field(default_factory=dict)
    dur: dict = field(default_factory=dict)
    plan_var: dict = field(default_factory=dict)
    assign: dict = field(default_factory=dict)  # (job, plan, k, robot) -> bool
    arcs: dict = field(default_factory=dict)  # robot -> {(i, j): bool}; node 0 is the start
    presence: dict = field(default_factory=dict)  # (job, robot) -> bool: the robot works on the job
    doing: dict = field(default_factory=dict)  # (job, robot, operation) -> [bool]: the robot does that operation
    makespan: cp_model.IntVar | None = None
    objectives: dict = field(default_factory=dict)
    groups: list[tuple[cp_model.IntVar, Group]] = field(default_factory=list)
    warm: Schedule | None = None
    #: the robots available to the schedule (not down)
    robots: list[ir.Robot] = field(default_factory=list)

    def summary(self) -> dict:
        proto = self.cp.proto
        return {
            "variables": len(proto.variables),
            "constraints": len(proto.constraints),
            "horizon": self.horizon,
            "tick": self.timing.tick,
            "time_unit": self.model.units.time,
            "duration": self.timing.statistic,
            "rounding": self.timing.rounding,
            "jobs": len(self.jobs),
            "robots": len(self.robots),
        }


def _error(code: str, message: str, span=None, help=None, notes=None) -> SpdlError:
    return SpdlError([Diagnostic(code, message, span, notes=list(notes or []), help=help)])


class Budget:
    """One time budget for a whole solve: compiling, the warm start, every objective stage and
    ``explain`` draw from it, so ``time_limit`` bounds the command."""

    def __init__(self, seconds: float):
        self.seconds = float(seconds)
        self.started = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def remaining(self) -> float:
        return max(0.0, self.seconds - self.elapsed())

    def stage(self, stages_left: int, floor: float = 0.05) -> float:
        """Seconds for the next of ``stages_left`` stages: an equal share of what remains."""
        return max(floor, self.remaining() / max(1, stages_left))


def compile_model(model: ir.Model, options: Options | None = None, explain: bool = False,
                  budget: Budget | None = None, instance: Instance | None = None) -> Compiled:
    """The CpModel of ``model``: one method of :class:`_Builder` per rule of the shared semantics."""
    options = options or Options()
    budget = budget or Budget(options.time_limit)
    if instance is None or instance.statistic != options.duration:
        instance = Instance(model, options.duration)
    robots = [instance.robot_objs[i] for i in instance.available]
    for spec in instance.jobs:
        if not spec.options and not any(all(slot for slot in plan) for plan in spec.slots):
            down = [r.name for r in instance.robots if not r.available]
            raise _error("E604", f"job `{spec.name}` cannot be staffed with the robots available",
                         model.span_of("job", spec.name),
                         notes=[f"robots down: {', '.join(down)}"] if down else [], help="bring a robot back or add a plan")
    _refuse_placeless_jobs_between_travel(model, instance)
    warm, hint_only = _warm_start(model, instance, options, budget)
    builder = _Builder(model, instance, options, explain, warm, hint_only, robots)
    builder.jobs()
    builder.precedence()
    builder.robot_sequences()
    builder.continuity()
    builder.load_bound()
    builder.objectives()
    c = builder.c
    if warm is not None:
        hint(c, warm)
    return c


def _warm_start(model: ir.Model, instance: Instance, options: Options, budget: Budget) -> tuple[Schedule | None, bool]:
    """The list-scheduling ECT (robots committed ahead), improved by local search within the budget:
    ``(schedule, hint_only)``; a warm start that breaks a rule (e.g. a deadline) is a hint, not a horizon."""
    if not options.warm_start or not instance.jobs:
        return None, True
    if options.hint is not None and not verify(model, options.hint):
        warm = options.hint
    else:
        try:  # full-knowledge ECT is quadratic: above WINDOW_ABOVE jobs it sees a window of the queue
            window = ECT_WINDOW if len(instance.jobs) > WINDOW_ABOVE else None
            warm = dispatch(model, "ect", commit="early", instance=instance, window=window)
        except DispatchError:
            return None, True
    seconds = options.improve_seconds or 0.0  # no fixed phase: the routes search runs beside CP-SAT instead
    seconds = min(seconds, 0.5 * budget.remaining())
    if seconds > 0:
        warm = improve(model, warm, seconds, options.seed, instance=instance)
    return warm, bool(verify(model, warm))


class _Builder:
    """Typed variables and one method per rule; each guarded rule records what to blame (``explain``)."""

    def __init__(self, model: ir.Model, instance: Instance, options: Options, explain: bool,
                 warm: Schedule | None, hint_only: bool, robots: list[ir.Robot]):
        self.m, self.inst, self.options, self.explain = model, instance, options, explain
        self.criteria = list(options.objective or model.objective)
        self.robots = robots
        self.specs = instance.jobs
        self.by_name = {s.name: s for s in self.specs}
        timing = instance.timing
        jobs = instance.job_objs
        travels = any(instance.travels(r.index) for r in self._starts())
        if warm is not None and self.criteria[0] == "makespan" and not hint_only and travels:
            # a valid warm start bounds the optimum; the safe sum below asks for travel from every job's end
            # to every job's start (752,000 travels at 500 jobs: a third of the compile time). Without travel
            # the sum is cheap, and CP-SAT proves job shops faster in its wider domains than in the warm
            # start's (la19, 5 seeds: median 4.0 s against 4.9 s; docs/benchmarks.md)
            horizon = timing.ticks(warm.makespan)  # type: ignore[arg-type]
        else:
            safe = max([s.release for s in self.specs] + [instance.robots[r.index].free for r in self._starts()] + [0])
            ends = list(dict.fromkeys(s.end for s in self.specs))
            for spec in self.specs:
                longest = max((instance.duration(r, op) + (spec.carry[r] if spec.carry else 0)  # type: ignore[operator]
                               for plan, slots in zip(spec.plans, spec.slots, strict=True)
                               for op, slot in zip((o.operation for o in plan.operations), slots, strict=True)
                               for r in slot), default=0)
                travel = max((instance.travel(r.index, a, spec.start) for r in self._starts()
                              for a in [r.location, *ends]), default=0) if travels else 0
                safe += longest + travel
            horizon = safe
        self.c = Compiled(model, cp_model.CpModel(), timing, horizon, jobs, warm=warm, robots=robots)
        self.intervals: dict[str, list] = {r.name: [] for r in robots}
        self.load_terms: list = []
        self.travel_terms: list = []

    def _starts(self):
        return [self.inst.robots[i] for i in self.inst.available]

    def guard(self, group: Group):
        literal = self.c.cp.new_bool_var(f"guard:{group.code}:{':'.join(map(str, group.key))}")
        self.c.groups.append((literal, group))
        if not self.explain:
            self.c.cp.add(literal == 1)
        return literal

    # -------------------------------------------------------------- rules
    def jobs(self) -> None:
        """Start, duration, end; one plan; one robot per operation; the duration is the longest operation;
        an optional interval per (job, robot); release, the robot's start state and the deadline."""
        c, cp, inst, horizon = self.c, self.c.cp, self.inst, self.c.horizon
        names = [r.name for r in inst.robot_objs]
        for spec in self.specs:
            n = spec.name
            s = cp.new_int_var(0, horizon, f"S[{n}]")
            e = cp.new_int_var(0, horizon, f"E[{n}]")
            d = cp.new_int_var(0, horizon, f"D[{n}]")
            cp.add(e == s + d)
            c.start[n], c.end[n], c.dur[n] = s, e, d
            cp.add(s >= spec.release)
            plan_vars, op_durations = [], []
            used_by: dict[str, list] = {}
            for plan, slots in zip(spec.plans, spec.slots, strict=True):
                x = cp.new_bool_var(f"plan[{n}][{plan.name}]")
                c.plan_var[(n, plan.name)] = x
                plan_vars.append(x)
                if not all(slots):
                    cp.add(x == 0)
                    continue
                per_robot_in_plan: dict[str, list] = {}
                for k, (op, slot) in enumerate(zip(plan.operations, slots, strict=True)):
                    choices, term = [], []
                    for ri in slot:
                        r = names[ri]
                        y = cp.new_bool_var(f"y[{n}][{plan.name}][{k}][{r}]")
                        c.assign[(n, plan.name, k, r)] = y
                        c.doing.setdefault((n, r, op.operation), []).append(y)
                        choices.append(y)
                        t = inst.duration(ri, op.operation) + (spec.carry[ri] if spec.carry else 0)  # type: ignore[operator]
                        term.append(t * y)
                        self.load_terms.append(t * y)
                        per_robot_in_plan.setdefault(r, []).append(y)
                        used_by.setdefault(r, []).append(y)
                    cp.add(sum(choices) == x)
                    op_durations.append(sum(term))
                for ys in per_robot_in_plan.values():
                    if len(ys) > 1:
                        cp.add_at_most_one(ys)
            cp.add_exactly_one(plan_vars)
            cp.add_max_equality(d, op_durations or [0])
            for r, ys in used_by.items():
                u = cp.new_bool_var(f"u[{n}][{r}]")
                cp.add(u == sum(ys))
                c.presence[(n, r)] = u
                self.intervals[r].append(cp.new_optional_interval_var(s, d, e, u, f"iv[{n}][{r}]"))
                cp.add(s >= inst.robots[inst.robot_index[r]].free).only_enforce_if(u)
            if spec.deadline is not None:
                g = self.guard(Group("E601", f"job `{n}` cannot meet its deadline", ("job", n, "deadline"),
                                     "move the deadline, or relax what delays this job"))
                cp.add(e <= spec.deadline).only_enforce_if(g)
        c.makespan = cp.new_int_var(0, horizon, "makespan")
        for spec in self.specs:
            cp.add(c.makespan >= c.end[spec.name])

    def precedence(self) -> None:
        c = self.c
        for spec in self.specs:
            for p in spec.preds:
                c.cp.add(c.start[spec.name] >= c.end[self.specs[p].name])

    def robot_sequences(self) -> None:
        """No overlap per robot; where travel, continuity, energy or a travel objective matter, a circuit
        over the robot's jobs (node 0: its start) whose arcs carry ``S_next >= E_prev + travel``."""
        c, cp, inst = self.c, self.c.cp, self.inst
        continuity_robots = {inst.robot_objs[r].name for a, _, op in inst.continuity
                             for plan, slots in zip(self.specs[a].plans, self.specs[a].slots, strict=True)
                             for o, slot in zip(plan.operations, slots, strict=True) if o.operation == op for r in slot}
        for start in self._starts():
            name, ri = start.name, start.index
            cp.add_no_overlap(self.intervals[name])
            mine = [s for s in self.specs if (s.name, name) in c.presence]
            needs_travel = any(inst.travel(ri, a, j.start) > 0 for j in mine for a in [start.location] + [i.end for i in mine])
            uses_energy = start.capacity is not None
            if not mine or not (needs_travel or name in continuity_robots or "travel" in self.criteria or uses_energy):
                continue
            index = {j.name: i + 1 for i, j in enumerate(mine)}
            arcs = {}
            idle = cp.new_bool_var(f"idle[{name}]")
            literals = [(0, 0, idle)]
            for j in mine:
                u = c.presence[(j.name, name)]
                literals.append((index[j.name], index[j.name], ~u))
                first = cp.new_bool_var(f"first[{name}][{j.name}]")
                last = cp.new_bool_var(f"last[{name}][{j.name}]")
                literals += [(0, index[j.name], first), (index[j.name], 0, last)]
                arcs[(0, index[j.name])] = first
                arcs[(index[j.name], 0)] = last
                t0 = inst.travel(ri, start.location, j.start)
                cp.add(c.start[j.name] >= start.free + t0).only_enforce_if(first)
                if t0:
                    self.travel_terms.append(t0 * first)
            for a in mine:
                for b in mine:
                    if a is b:
                        continue
                    lit = cp.new_bool_var(f"arc[{name}][{a.name}->{b.name}]")
                    literals.append((index[a.name], index[b.name], lit))
                    arcs[(index[a.name], index[b.name])] = lit
                    t = inst.travel(ri, a.end, b.start)
                    cp.add(c.start[b.name] >= c.end[a.name] + t).only_enforce_if(lit)
                    if t:
                        self.travel_terms.append(t * lit)
            cp.add_circuit(literals)
            c.arcs[name] = {"index": index, "arcs": arcs, "idle": idle}
            if uses_energy:
                self._energy(start, mine, index, arcs)

    def _energy(self, start, mine: list, index: dict[str, int], arcs: dict) -> None:
        """The robot's operations and travel (per distance beyond its reach) within its budget."""
        c, cp, inst, name = self.c, self.c.cp, self.inst, start.name
        terms = []
        for (jn, pn, k, rr), y in c.assign.items():
            if rr == name:
                plan = next(p for p in self.by_name[jn].plans if p.name == pn)
                terms.append(int(round(inst.op_energy(start.index, plan.operations[k].operation) * ENERGY_SCALE)) * y)
        inverse = {i: jn for jn, i in index.items()}
        for (i, j), lit in arcs.items():
            if j == 0:
                continue
            src = start.location if i == 0 else self.by_name[inverse[i]].end
            used = inst.travel_energy(start.index, src, self.by_name[inverse[j]].start)
            if used:
                terms.append(int(round(used * ENERGY_SCALE)) * lit)
        g = self.guard(Group("E602", f"robot `{name}` cannot do its share within its energy budget",
                             ("robot", name, "energy"), "raise the robot's `energy`, or let other robots take jobs"))
        cp.add(sum(terms) <= int(math.floor(start.capacity * ENERGY_SCALE + 1e-6))).only_enforce_if(g)

    def continuity(self) -> None:
        """(A -> B, op): the robot doing ``op`` in A does it in B, and goes straight from A to B."""
        c, cp = self.c, self.c.cp
        for a, b, op in self.inst.continuity:
            src, dst = self.specs[a].name, self.specs[b].name
            g = self.guard(Group("E603", f"continuity `{src} -> {dst}` on `{op}` cannot be carried",
                                 ("continuity", src, dst, op), "relax the robot restrictions or the deadlines"))
            for r in self.robots:
                za = c.doing.get((src, r.name, op), [])
                zb = c.doing.get((dst, r.name, op), [])
                if not za:
                    continue
                cp.add(sum(za) <= sum(zb)).only_enforce_if(g)
                info = c.arcs.get(r.name)
                if info is not None:
                    lit = info["arcs"].get((info["index"][src], info["index"].get(dst, -1)))
                    if lit is None:
                        cp.add(sum(za) == 0).only_enforce_if(g)
                    else:
                        for z in za:
                            cp.add(lit >= z).only_enforce_if(g)

    def load_bound(self) -> None:
        """Redundant: every robot's work plus travel fits before the makespan."""
        if self.robots and self.load_terms:
            makespan = self.c.makespan
            assert makespan is not None  # (created with the horizon)
            self.c.cp.add(sum(self.load_terms) + sum(self.travel_terms) <= len(self.robots) * makespan)

    def objectives(self) -> None:
        c = self.c
        c.objectives = {
            "makespan": c.makespan,
            "weighted_completion": sum(int(round(j.weight * WEIGHT_SCALE)) * c.end[j.name] for j in c.jobs),
            "travel": sum(self.travel_terms),
        }


def _refuse_placeless_jobs_between_travel(model: ir.Model, instance: Instance) -> None:
    """A robot leaves a job with no location from wherever it was before; per-pair travel arcs cannot say
    that, so CP-SAT refuses such a job rather than let the robot jump (the dispatchers and the MDP handle it)."""
    none = instance.locations.none
    for ri in instance.available:
        r = instance.robot_objs[ri]
        if not instance.travels(ri):
            continue
        mine = [s for s in instance.jobs if any(ri in slot for slots in s.slots for slot in slots)]
        placed = [s for s in mine if s.start != none]
        placeless = [s for s in mine if s.start == none or s.end == none]
        if placed and placeless:
            job = placeless[0]
            raise _error("E606", f"CP-SAT cannot schedule job `{job.name}`: it has no location, but robot `{r.name}` "
                         "travels between located jobs and could do it", model.span_of("job", job.name),
                         notes=[f"{len(placeless)} such job(s): " + ", ".join(j.name for j in placeless[:5])],
                         help="give the job a place (`at = ...`), or use `--method ect`")


def hint(c: Compiled, warm: Schedule) -> None:
    """Hint every variable of ``c`` with the schedule ``warm`` (its plans, robots, times, sequences)."""
    cp, timing = c.cp, c.timing
    by_job = warm.by_job()
    assigned_robots: dict[str, list[tuple[int, str]]] = {}
    for job in c.jobs:
        entry = by_job.get(job.name)
        if entry is None:
            return
        s, e = timing.ticks(entry.start), timing.ticks(entry.end)
        cp.add_hint(c.start[job.name], s)
        cp.add_hint(c.end[job.name], e)
        cp.add_hint(c.dur[job.name], e - s)
        plan = next(p for p in job.plans if p.name == entry.plan)
        keys = operation_keys([op.operation for op in plan.operations])
        for p in job.plans:
            cp.add_hint(c.plan_var[(job.name, p.name)], p.name == plan.name)
        chosen = {(plan.name, k, entry.robots[key]) for k, key in enumerate(keys)}
        for (jn, pn, k, r), y in c.assign.items():
            if jn == job.name:
                cp.add_hint(y, (pn, k, r) in chosen)
        for _, _, r in chosen:
            assigned_robots.setdefault(r, []).append((s, job.name))
        working = {r for _, _, r in chosen}
        for (jn, r), u in c.presence.items():
            if jn == job.name:
                cp.add_hint(u, r in working)
    assert c.makespan is not None and warm.makespan is not None  # (a compiled model; a verified warm start)
    cp.add_hint(c.makespan, timing.ticks(warm.makespan))
    for robot, info in c.arcs.items():
        sequence = [name for _, name in sorted(assigned_robots.get(robot, []))]
        taken = set()
        index = info["index"]
        nodes = [0] + [index[n] for n in sequence] + [0]
        if len(nodes) > 2:
            taken = set(zip(nodes, nodes[1:], strict=False))
        for arc, lit in info["arcs"].items():
            cp.add_hint(lit, arc in taken)
        cp.add_hint(info["idle"], not sequence)


#: (a status of ``None``, no solve run, spells itself)
_STATUS: dict[cp_model.CpSolverStatus | None, str] = {
    cp_model.OPTIMAL: "optimal",
    cp_model.FEASIBLE: "feasible",
    cp_model.INFEASIBLE: "infeasible",
    cp_model.MODEL_INVALID: "invalid",
    cp_model.UNKNOWN: "unknown",
}


def _scale(criterion: str, tick: float) -> float:
    return tick / WEIGHT_SCALE if criterion == "weighted_completion" else tick


@dataclass
class Progress:
    """One event of a solve: seconds since it started, the best objective and bound so far (model
    units; ``None`` when unknown), and the phase (``compile``, ``routes``, ``cpsat``, ``stage N``, ``done``)."""

    elapsed: float
    objective: float | None
    bound: float | None
    phase: str

    @property
    def gap(self) -> float | None:
        if self.objective is None or self.bound is None or self.objective == 0:
            return None
        return max(0.0, (self.objective - self.bound) / abs(self.objective))


class _Tracker:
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
    def __init__(self, tracker: _Tracker, scale: float):
        super().__init__()
        self.tracker, self.scale = tracker, scale

    def on_solution_callback(self) -> None:
        self.tracker.solution(self.objective_value * self.scale)
        self.tracker.bounded(self.best_objective_bound * self.scale)


def _reserve(budget: Budget, jobs: int) -> float:
    """Seconds kept back at the end of a solve for reading, checking and writing the schedule."""
    return min(0.25 * budget.seconds, 0.05 + 0.02 * budget.seconds + 2e-4 * jobs)


def _solver(options: Options, seconds: float, workers: int | None = None) -> cp_model.CpSolver:
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = workers or options.workers
    solver.parameters.random_seed = options.seed
    solver.parameters.cp_model_probing_level = 0  # probing costs seconds on circuits and rarely pays here
    solver.parameters.max_time_in_seconds = max(0.01, seconds)
    return solver


def solve(model: ir.Model, options: Options | None = None) -> Schedule:
    """Solve ``model`` to a schedule; an infeasible model raises :class:`SpdlError` explaining why.

    ``options.time_limit`` bounds everything (one :class:`Budget`: compiling, the warm start, the search,
    every objective stage, ``explain``). Models where robots travel (per-robot circuits) run the routes
    search (:mod:`spdl.scheduling.routes`) in this thread while CP-SAT works on the full model with the
    other workers; models without (job shops) go straight to CP-SAT with the dispatcher's hint. Above
    :data:`LEAN_ABOVE` jobs with travel no CP-SAT model is built. The schedule's ``objective`` is the
    first criterion's value *of the schedule returned* and ``makespan`` its last end."""
    options = options or Options()
    budget = Budget(options.time_limit)
    tracker = _Tracker(options, budget)
    tracker.enter("compile")
    instance = Instance(model, options.duration)
    criteria = list(options.objective or model.objective)
    if _lean(instance, options, criteria):
        return _solve_lean(model, instance, options, budget, tracker, criteria)
    c = compile_model(model, options, budget=budget, instance=instance)
    compile_seconds = budget.elapsed()
    if not c.jobs:
        return Schedule(status="optimal", objective=0.0, makespan=0.0, lower_bound=0.0, gap=0.0, tick=c.timing.tick,
                        method="cpsat", duration=options.duration, compile_seconds=compile_seconds,
                        solve_seconds=budget.elapsed(), best_seconds=0.0, stages={k: 0.0 for k in criteria})
    warm_ok = c.warm is not None and not verify(model, c.warm)
    if warm_ok:
        tracker.solution(objective_value(model, c.warm, criteria[0], instance))  # type: ignore[arg-type]
    reserve = _reserve(budget, len(c.jobs))
    routed: Schedule | None = None
    routing = bool(c.arcs) and warm_ok and len(c.jobs) >= 4
    status = None
    lower_bound = None
    solution: dict | None = None
    first = 0
    if routing and options.workers > 1:
        # the routes search here, CP-SAT on the full model in a thread (its workers release the GIL); with
        # several criteria the first gets 60% of the time, then CP-SAT goes on from the better schedule
        share = 1.0 if len(criteria) == 1 else 0.6
        routed, code, solution, lower_bound = _race(model, c, instance, options, budget, tracker, criteria[0],
                                                    share * max(0.0, budget.remaining() - reserve))
        status = code
        first = 1
        if len(criteria) > 1:
            candidates = [x for x in (routed, _as_schedule(c, solution, options)) if x is not None and not verify(model, x)]
            if candidates:
                best = min(candidates, key=lambda x: objective_value(model, x, criteria[0], instance))
                c.cp.add(c.objectives[criteria[0]] <= _stage_value(c, best, criteria[0], instance))
                c.cp.clear_hints()
                hint(c, best)
                status = cp_model.FEASIBLE if status != cp_model.OPTIMAL else status
    elif not routing and warm_ok and criteria[0] == "makespan":
        # no circuits (a job shop): the warm start's makespan is the horizon, but its hint slows the proof
        # (la06 0.24 s without it against 0.74 s, la13 0.66 against 2.9, la16 8.3 against 9.9)
        c.cp.clear_hints()
    elif routing:
        tracker.enter("routes")
        seconds = (0.6 if len(criteria) == 1 else 0.3) * max(0.0, budget.remaining() - reserve)
        routed = improve_routes(model, c.warm, seconds, options.seed, instance=instance, criterion=criteria[0],  # type: ignore[arg-type]
                                report=lambda _s, v: tracker.solution(v * instance.tick))
        c.cp.clear_hints()
        hint(c, routed)
    for stage in range(first, len(criteria)):
        criterion = criteria[stage]
        expr = c.objectives[criterion]
        c.cp.minimize(expr)
        tracker.enter("cpsat" if len(criteria) == 1 else f"stage {stage + 1}: {criterion}")
        seconds = max(0.0, budget.remaining() - reserve) / (len(criteria) - stage)
        solver = _solver(options, seconds)
        code = solver.solve(c.cp, _Callback(tracker, _scale(criterion, c.timing.tick)) if stage == 0 else None)
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            if stage == 0:
                status = code
                if code == cp_model.UNKNOWN and math.isfinite(solver.best_objective_bound):
                    lower_bound = solver.best_objective_bound * _scale(criterion, c.timing.tick)  # still proven
                break
            continue
        value = int(round(solver.objective_value))
        solution = _read(c, solver)
        if stage == 0:
            status = code
            lower_bound = solver.best_objective_bound * _scale(criterion, c.timing.tick)
            tracker.bounded(lower_bound)
        elif code != cp_model.OPTIMAL:
            status = cp_model.FEASIBLE if status == cp_model.OPTIMAL else status
        if stage < len(criteria) - 1:
            c.cp.add(expr <= value)
            c.cp.clear_hints()
            for var, val in solution["hints"]:
                c.cp.add_hint(var, val)
    if status == cp_model.INFEASIBLE:
        raise explain(model, options, budget)
    schedule: Schedule | None = None
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE) and solution is not None:
        schedule = _as_schedule(c, solution, options, _STATUS[status])

    def rank(x: Schedule) -> tuple[float, ...]:  # lexicographic, as the objective
        return tuple(objective_value(model, x, k, instance) for k in criteria)

    fallback = routed if routed is not None and not verify(model, routed) else (c.warm if warm_ok else None)
    if fallback is not None and (schedule is None or rank(fallback) < rank(schedule)):
        # the routes search (or, out of time before CP-SAT reported anything, the warm start) is the best known
        schedule = fallback.model_copy(update={"status": "feasible", "method": "cpsat"})
    if schedule is None:
        raise _error("E605", f"CP-SAT found no schedule within {options.time_limit:g} s (status {_STATUS.get(status, status)})",
                     help="raise --time-limit, or try --method ect for a quick schedule")
    return _finish(model, schedule, instance, criteria, lower_bound, budget, tracker, compile_seconds)


def _as_schedule(c: Compiled, solution: dict | None, options: Options, status: str = "feasible") -> Schedule | None:
    if solution is None:
        return None
    return Schedule(status=status, makespan=solution["makespan"], tick=c.timing.tick, jobs=solution["jobs"],
                    method="cpsat", duration=options.duration)


def _stage_value(c: Compiled, schedule: Schedule, criterion: str, instance: Instance) -> int:
    """``criterion`` of ``schedule`` in the solver's integer units (what ``c.objectives[criterion]`` equals)."""
    timing = c.timing
    if criterion == "makespan":
        return max((timing.ticks(e.end) for e in schedule.jobs), default=0)
    if criterion == "weighted_completion":
        weights = {j.name: j.weight for j in c.jobs}
        return sum(int(round(weights[e.job] * WEIGHT_SCALE)) * timing.ticks(e.end) for e in schedule.jobs)
    return int(round(objective_value(c.model, schedule, "travel", instance) / instance.tick))


def _finish(model: ir.Model, schedule: Schedule, instance: Instance, criteria: list[str], lower_bound: float | None,
            budget: Budget, tracker: _Tracker, compile_seconds: float) -> Schedule:
    stages = {k: objective_value(model, schedule, k, instance) for k in dict.fromkeys(criteria)}
    objective = stages[criteria[0]]
    if lower_bound is not None and lower_bound > objective:  # a bound read in a later stage's rounding
        lower_bound = objective
    tracker.solution(objective)
    tracker.bounded(lower_bound)
    gap = None
    if lower_bound is not None and objective:
        gap = max(0.0, (objective - lower_bound) / abs(objective))
    elif lower_bound is not None:
        gap = 0.0
    status = schedule.status
    if status == "feasible" and lower_bound is not None and gap == 0.0:
        status = "optimal"
    tracker.enter("done")
    return schedule.model_copy(update={"objective": objective, "lower_bound": lower_bound, "gap": gap, "status": status,
                                       "stages": stages, "compile_seconds": round(compile_seconds, 4),
                                       "solve_seconds": round(budget.elapsed(), 4),
                                       "best_seconds": round(tracker.best_at if tracker.best_at is not None else budget.elapsed(), 4)})


def _lean(instance: Instance, options: Options, criteria: list[str]) -> bool:
    """A model too large for the dense circuits, where robots travel: the routes search alone."""
    if len(instance.jobs) <= LEAN_ABOVE or not options.warm_start or not instance.travel_on:
        return False
    return any(instance.travels(i) for i in instance.available)


def _solve_lean(model: ir.Model, instance: Instance, options: Options, budget: Budget, tracker: _Tracker,
                criteria: list[str]) -> Schedule:
    """ECT (windowed above :data:`WINDOW_ABOVE` jobs), then ruin and recreate until the budget ends; no bound."""
    for spec in instance.jobs:
        if not spec.options:
            raise _error("E604", f"job `{spec.name}` cannot be staffed with the robots available",
                         model.span_of("job", spec.name), help="bring a robot back or add a plan")
    warm, _ = _warm_start(model, instance, options, budget)
    compile_seconds = budget.elapsed()
    if warm is None:
        raise _error("E605", "no schedule found: the dispatcher deadlocked on this model",
                     help="try --method cpsat on a smaller model to have it explained")
    tracker.solution(objective_value(model, warm, criteria[0], instance))
    tracker.enter("routes")
    seconds = max(0.0, budget.remaining() - _reserve(budget, len(instance.jobs)) - 1e-4 * len(instance.jobs))
    scale = instance.tick
    best = improve_routes(model, warm, seconds, options.seed, instance=instance, criterion=criteria[0],
                          report=lambda _s, v: tracker.solution(v * scale))
    if verify(model, best):
        best = warm
    schedule = best.model_copy(update={"status": "feasible", "method": "cpsat"})
    return _finish(model, schedule, instance, criteria, None, budget, tracker, compile_seconds)


def _race(model: ir.Model, c: Compiled, instance: Instance, options: Options, budget: Budget, tracker: _Tracker,
          criterion: str, seconds: float):
    """The routes search in this thread, CP-SAT (the other workers) in another, both until the budget ends
    or CP-SAT proves optimality. ``(routes schedule, CP-SAT status, CP-SAT solution, bound)``."""
    expr = c.objectives[criterion]
    c.cp.minimize(expr)
    scale = _scale(criterion, c.timing.tick)
    workers = max(1, options.workers - 1)
    solver = _solver(options, seconds, workers)
    # the routes search finds the schedules; CP-SAT's part is mostly the bound, and the circuits' full LP
    # (cuts included) is what gives one (the paper's projects, 10 s: bound 96-103 against 80-91 at level 1)
    solver.parameters.linearization_level = 2
    proven = threading.Event()
    out: dict = {}

    def run_cpsat() -> None:
        code = solver.solve(c.cp, _Callback(tracker, scale))
        out["code"] = code
        if code in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            out["solution"] = _read(c, solver)
        if code in (cp_model.OPTIMAL, cp_model.FEASIBLE, cp_model.UNKNOWN) and math.isfinite(solver.best_objective_bound):
            out["bound"] = solver.best_objective_bound * scale  # a proven bound even when nothing was reported
        if code in (cp_model.OPTIMAL, cp_model.INFEASIBLE, cp_model.MODEL_INVALID):
            proven.set()

    tracker.enter("routes + cpsat")
    thread = threading.Thread(target=run_cpsat, name="spdl-cpsat", daemon=True)
    thread.start()
    routed = improve_routes(model, c.warm, seconds, options.seed, instance=instance, criterion=criterion,  # type: ignore[arg-type]
                            report=lambda _s, v: tracker.solution(v * instance.tick), should_stop=proven.is_set)
    solver.stop_search()
    thread.join()
    bound = out.get("bound")
    tracker.bounded(bound)
    return routed, out.get("code"), out.get("solution"), bound


def objective_value(model: ir.Model, schedule: Schedule, criterion: str, instance: Instance) -> float:
    """The value of ``criterion`` for ``schedule``, computed from the schedule itself (model time units)."""
    if criterion == "makespan":
        return max((e.end for e in schedule.jobs), default=0.0)
    if criterion == "weighted_completion":
        weights = {j.name: j.weight for j in model.jobs}
        return sum(weights[e.job] * e.end for e in schedule.jobs)
    # travel: each robot's jobs in start order, from its start location
    per_robot: dict[str, list] = {}
    for e in schedule.jobs:
        for robot in e.robots.values():
            per_robot.setdefault(robot, []).append(e)
    specs = {s.name: s for s in instance.jobs}
    total = 0
    for robot, entries in per_robot.items():
        start = instance.robots[instance.robot_index[robot]]
        where = start.location
        for e in sorted(entries, key=lambda e: (e.start, e.end)):
            spec = specs[e.job]
            total += instance.travel(start.index, where, spec.start)
            if spec.end != instance.locations.none:
                where = spec.end
    return total * instance.tick


def solution_jobs(c: Compiled, solver: cp_model.CpSolver) -> list[ScheduledJob]:
    """The solver's solution as schedule entries (each job's plan, robots, start and end), by start."""
    timing = c.timing
    entries = []
    for job in c.jobs:
        plan = next(p for p in job.plans if solver.boolean_value(c.plan_var[(job.name, p.name)]))
        keys = operation_keys([op.operation for op in plan.operations])
        robots = {}
        for k, key in enumerate(keys):
            robots[key] = next(r for (jn, pn, kk, r), y in c.assign.items()
                               if jn == job.name and pn == plan.name and kk == k and solver.boolean_value(y))
        s, e = solver.value(c.start[job.name]), solver.value(c.end[job.name])
        entries.append(ScheduledJob(job=job.name, plan=plan.name, start=timing.time(s), end=timing.time(e), robots=robots))
    entries.sort(key=lambda e: (e.start, e.job))
    return entries


def _read(c: Compiled, solver: cp_model.CpSolver) -> dict:
    """The solution's entries, makespan and every variable's value (the hints of the next stage)."""
    entries = solution_jobs(c, solver)
    hints = []
    for var in list(c.start.values()) + list(c.end.values()) + list(c.dur.values()) + [c.makespan]:
        hints.append((var, solver.value(var)))
    for var in list(c.plan_var.values()) + list(c.assign.values()):
        hints.append((var, solver.boolean_value(var)))
    return {"jobs": entries, "makespan": max((e.end for e in entries), default=0.0), "hints": hints}


def explain(model: ir.Model, options: Options, budget: Budget | None = None) -> SpdlError:
    """Why is the model infeasible? The guarded groups in a minimal-ish conflict, as diagnostics.
    It draws on what is left of the budget (at least 1 s, so a quick infeasibility is still explained)."""
    budget = budget or Budget(options.time_limit)
    c = compile_model(model, Options(**{**options.__dict__, "warm_start": False}), explain=True, budget=budget)
    c.cp.add_assumptions([literal for literal, _ in c.groups])
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.max_time_in_seconds = max(1.0, budget.remaining())
    code = solver.solve(c.cp)
    diagnostics = []
    if code == cp_model.INFEASIBLE:
        core = set(solver.sufficient_assumptions_for_infeasibility())
        conflict = [g for literal, g in c.groups if literal.index in core]
        notes = [f"together with: {g.message}" for g in conflict[1:]]
        for i, g in enumerate(conflict):
            figure = _deadline_figure(model, options, budget, c, g, conflict) if g.code == "E601" else []
            diagnostics.append(Diagnostic(g.code, g.message, model.span_of(*g.key) or model.span_of(*g.key[:2]),
                                          notes=figure + (notes if i == 0 else [f"in conflict with: {conflict[0].message}"]),
                                          help=g.help))
    if not diagnostics:
        diagnostics.append(Diagnostic("E604", "the model is infeasible: no schedule satisfies precedence, releases and staffing",
                                      help="check releases, robots down, and the precedence graph"))
    return SpdlError(diagnostics)


def _deadline_figure(model: ir.Model, options: Options, budget: Budget, c: Compiled, group: Group,
                     conflict: list[Group]) -> list[str]:
    """Notes that say by how much a deadline in conflict is missed: the cheap bound of
    :func:`spdl.lang.checks.earliest_finishes` when it already exceeds the deadline, else the earliest end
    CP-SAT finds with every rule but the conflicting deadlines kept (proven, or a range when time runs out)."""
    from spdl.lang.checks import bound_note, earliest_finishes

    name = group.key[1]
    job = next((j for j in model.jobs if j.name == name), None)
    if job is None or job.deadline is None:
        return []
    timing, unit = c.timing, model.units.time
    deadline = f"the deadline is {job.deadline:g} {unit}"
    bound = earliest_finishes(model, timing).get(name)
    if bound is not None and bound[0] > timing.latest(job.deadline):
        return [f"`{name}` cannot end before {bound[0] * timing.tick:g} {unit}; {deadline}", bound_note(bound[1], timing)]
    seconds = min(2.0, max(0.5, 0.5 * budget.remaining()))
    if seconds <= 0 or name not in c.end:
        return []
    earliest = compile_model(model, Options(**{**options.__dict__, "warm_start": False}), explain=True,
                             budget=Budget(seconds))
    keys = {g.key for g in conflict if g.code == "E601"}
    for literal, g in earliest.groups:
        if g.key not in keys:
            earliest.cp.add(literal == 1)
    earliest.cp.minimize(earliest.end[name])
    solver = _solver(Options(workers=1, seed=options.seed), seconds, workers=1)
    code = solver.solve(earliest.cp)
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return []
    value = solver.objective_value * timing.tick
    low = solver.best_objective_bound * timing.tick
    others = "every other rule kept" if len(keys) == 1 else "every other rule but the deadlines in conflict kept"
    if code == cp_model.OPTIMAL:
        found = f"the earliest `{name}` can end, {others}, is {value:g} {unit}"
    else:
        found = f"the earliest `{name}` can end, {others}, is between {low:g} and {value:g} {unit}"
    if len(keys) > 1 and value <= job.deadline:
        return [f"{found}; {deadline}: alone it is met, not together with the other deadlines"]
    return [f"{found}; {deadline}"]
