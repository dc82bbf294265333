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
  hinted and, for a makespan objective, its makespan is the horizon.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from ortools.sat.python import cp_model

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.scheduling.dispatch import DispatchError, dispatch
from spdl.scheduling.improve import improve
from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_keys
from spdl.scheduling.verify import verify
from spdl.semantics.timing import Timing
from spdl.structure import eligible_robots, plan_staffable

ENERGY_SCALE = 1000
WEIGHT_SCALE = 1000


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


def compile_model(model: ir.Model, options: Options | None = None, explain: bool = False) -> Compiled:
    options = options or Options()
    timing = Timing(model, options.duration)
    state = model.state.robots
    robots = [r for r in model.robots if state.get(r.name, ir.RobotState()).available]
    done = set(model.state.jobs_done)
    jobs = [j for j in model.jobs if j.name not in done]
    for job in jobs:
        if not any(plan_staffable(model, job, p, robots=robots) for p in job.plans):
            down = [r.name for r in model.robots if r not in robots]
            raise _error("E604", f"job `{job.name}` cannot be staffed with the robots available", model.span_of("job", job.name),
                         notes=[f"robots down: {', '.join(down)}"] if down else [], help="bring a robot back or add a plan")
    criteria = list(options.objective or model.objective)
    _refuse_placeless_jobs_between_travel(model, jobs, robots)

    warm = None
    c_hint_only = True
    if options.warm_start and jobs:
        try:
            warm = dispatch(model, "ect", timing)
        except DispatchError:
            warm = None
        if warm is not None:
            seconds = options.improve_seconds
            if seconds is None:
                seconds = min(2.0, 0.2 * options.time_limit, 0.04 * len(jobs))  # small models need little
            if seconds > 0:
                warm = improve(model, warm, seconds, options.seed, timing)
            # a warm start that breaks a rule (e.g. a deadline the heuristics miss) is a hint, not a horizon
            c_hint_only = bool(verify(model, warm))

    free0 = {r.name: timing.ticks(state.get(r.name, ir.RobotState()).busy_until) for r in robots}
    loc0 = {r.name: (state[r.name].location if r.name in state and state[r.name].location else r.location) for r in robots}
    safe = max([timing.ticks(j.release) for j in jobs] + list(free0.values()) + [0])
    for job in jobs:
        longest = 0
        for plan in job.plans:
            for op in plan.operations:
                for r in eligible_robots(model, job, op, robots):
                    longest = max(longest, timing.op_duration(job, r, op.operation))
        travel = max((timing.travel(r.name, a, job.start) for r in robots
                      for a in [loc0[r.name]] + [j.end for j in jobs]), default=0)
        safe += longest + travel
    horizon = safe
    if warm is not None and criteria[0] == "makespan" and not c_hint_only:
        horizon = min(horizon, timing.ticks(warm.makespan))

    cp = cp_model.CpModel()
    c = Compiled(model, cp, timing, horizon, jobs, warm=warm, robots=robots)
    by_name = {j.name: j for j in jobs}
    names = set(by_name)

    def guard(group: Group):
        literal = cp.new_bool_var(f"guard:{group.code}:{':'.join(map(str, group.key))}")
        c.groups.append((literal, group))
        if not explain:
            cp.add(literal == 1)
        return literal

    per_robot_intervals: dict[str, list] = {r.name: [] for r in robots}
    presence = c.presence
    load_terms = []
    for job in jobs:
        n = job.name
        s = cp.new_int_var(0, horizon, f"S[{n}]")
        e = cp.new_int_var(0, horizon, f"E[{n}]")
        d = cp.new_int_var(0, horizon, f"D[{n}]")
        cp.add(e == s + d)
        c.start[n], c.end[n], c.dur[n] = s, e, d
        cp.add(s >= timing.ticks(job.release))
        plan_vars, op_durations = [], []
        used_by: dict[str, list] = {}
        for plan in job.plans:
            x = cp.new_bool_var(f"plan[{n}][{plan.name}]")
            c.plan_var[(n, plan.name)] = x
            plan_vars.append(x)
            if not plan_staffable(model, job, plan, robots=robots):
                cp.add(x == 0)
                continue
            per_robot_in_plan: dict[str, list] = {}
            for k, op in enumerate(plan.operations):
                choices = []
                term = []
                for r in eligible_robots(model, job, op, robots):
                    y = cp.new_bool_var(f"y[{n}][{plan.name}][{k}][{r}]")
                    c.assign[(n, plan.name, k, r)] = y
                    c.doing.setdefault((n, r, op.operation), []).append(y)
                    choices.append(y)
                    t = timing.op_duration(job, r, op.operation)
                    term.append(t * y)
                    load_terms.append(t * y)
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
            presence[(n, r)] = u
            per_robot_intervals[r].append(cp.new_optional_interval_var(s, d, e, u, f"iv[{n}][{r}]"))
            cp.add(s >= free0[r]).only_enforce_if(u)
        if job.deadline is not None:
            g = guard(Group("E601", f"job `{n}` cannot meet its deadline", ("job", n, "deadline"),
                            "move the deadline, or relax what delays this job"))
            cp.add(e <= int(math.floor(job.deadline / timing.tick + 1e-9))).only_enforce_if(g)

    for arc in model.precedence:
        if arc.source in names and arc.target in names:
            cp.add(c.start[arc.target] >= c.end[arc.source])

    continuity = [k for k in model.continuity if k.source in names and k.target in names]
    # robots that may have to go straight from a continuity's source to its target need a circuit
    continuity_robots = {
        r
        for k in continuity
        for p in by_name[k.source].plans
        for op in p.operations
        if op.operation == k.operation
        for r in eligible_robots(model, by_name[k.source], op, robots)
    }
    makespan = cp.new_int_var(0, horizon, "makespan")
    c.makespan = makespan
    for job in jobs:
        cp.add(makespan >= c.end[job.name])

    travel_terms = []
    for r in robots:
        name = r.name
        cp.add_no_overlap(per_robot_intervals[name])
        mine = [j for j in jobs if (j.name, name) in presence]
        needs_travel = any(
            timing.travel(name, a, j.start) > 0 for j in mine for a in [loc0[name]] + [i.end for i in mine]
        )
        uses_energy = r.energy_capacity is not None or (state.get(name) and state[name].energy is not None)
        if not mine or not (needs_travel or name in continuity_robots or "travel" in criteria or uses_energy):
            continue
        index = {j.name: i + 1 for i, j in enumerate(mine)}
        arcs = {}
        literals = []
        unused = cp.new_bool_var(f"idle[{name}]")
        literals.append((0, 0, unused))
        for j in mine:
            u = presence[(j.name, name)]
            literals.append((index[j.name], index[j.name], ~u))
            first = cp.new_bool_var(f"first[{name}][{j.name}]")
            last = cp.new_bool_var(f"last[{name}][{j.name}]")
            literals += [(0, index[j.name], first), (index[j.name], 0, last)]
            arcs[(0, index[j.name])] = first
            arcs[(index[j.name], 0)] = last
            t0 = timing.travel(name, loc0[name], j.start)
            cp.add(c.start[j.name] >= free0[name] + t0).only_enforce_if(first)
            if t0:
                travel_terms.append(t0 * first)
        for a in mine:
            for b in mine:
                if a is b:
                    continue
                lit = cp.new_bool_var(f"arc[{name}][{a.name}->{b.name}]")
                literals.append((index[a.name], index[b.name], lit))
                arcs[(index[a.name], index[b.name])] = lit
                t = timing.travel(name, a.end, b.start)
                cp.add(c.start[b.name] >= c.end[a.name] + t).only_enforce_if(lit)
                if t:
                    travel_terms.append(t * lit)
        cp.add_circuit(literals)
        c.arcs[name] = {"index": index, "arcs": arcs, "idle": unused}
        capacity = state[name].energy if name in state and state[name].energy is not None else r.energy_capacity
        if capacity is not None:
            terms = []
            for (jn, pn, k, rr), y in c.assign.items():
                if rr == name:
                    plan = next(p for p in by_name[jn].plans if p.name == pn)
                    terms.append(int(round(r.ability(plan.operations[k].operation).energy * ENERGY_SCALE)) * y)
            inverse = {i: jn for jn, i in index.items()}
            for (i, j), lit in arcs.items():
                if j == 0:
                    continue
                src = loc0[name] if i == 0 else by_name[inverse[i]].end
                dist = max(0.0, model.distance(src, by_name[inverse[j]].start) - r.reach)
                if dist and r.travel_energy:
                    terms.append(int(round(r.travel_energy * dist * ENERGY_SCALE)) * lit)
            g = guard(Group("E602", f"robot `{name}` cannot do its share within its energy budget",
                            ("robot", name, "energy"), "raise the robot's `energy`, or let other robots take jobs"))
            cp.add(sum(terms) <= int(math.floor(capacity * ENERGY_SCALE + 1e-6))).only_enforce_if(g)

    for k in continuity:
        g = guard(Group("E603", f"continuity `{k.source} -> {k.target}` on `{k.operation}` cannot be carried",
                        ("continuity", k.source, k.target, k.operation), "relax the robot restrictions or the deadlines"))
        for r in robots:
            za = c.doing.get((k.source, r.name, k.operation), [])
            zb = c.doing.get((k.target, r.name, k.operation), [])
            if not za:
                continue
            cp.add(sum(za) <= sum(zb)).only_enforce_if(g)
            info = c.arcs.get(r.name)
            if info is not None:
                lit = info["arcs"].get((info["index"][k.source], info["index"].get(k.target, -1)))
                if lit is None:
                    cp.add(sum(za) == 0).only_enforce_if(g)
                else:
                    for z in za:
                        cp.add(lit >= z).only_enforce_if(g)

    if robots and load_terms:
        # each robot's work plus travel fits before the makespan
        cp.add(sum(load_terms) + sum(travel_terms) <= len(robots) * makespan)

    c.objectives = {
        "makespan": makespan,
        "weighted_completion": sum(int(round(j.weight * WEIGHT_SCALE)) * c.end[j.name] for j in jobs),
        "travel": sum(travel_terms),
    }
    if warm is not None:
        _hint(c, warm)
    return c


def _refuse_placeless_jobs_between_travel(model: ir.Model, jobs: list[ir.Job], robots: list[ir.Robot]) -> None:
    """A robot leaves a job with no location from wherever it was before; per-pair travel arcs cannot say
    that, so CP-SAT refuses such a job rather than let the robot jump (the dispatchers and the MDP handle it)."""
    for r in robots:
        if r.speed is None:
            continue
        mine = [j for j in jobs if any(r.name in eligible_robots(model, j, op, [r]) for p in j.plans for op in p.operations)]
        placed = [j for j in mine if j.start is not None]
        placeless = [j for j in mine if j.start is None or j.end is None]
        if placed and placeless:
            job = placeless[0]
            raise _error("E606", f"CP-SAT cannot schedule job `{job.name}`: it has no location, but robot `{r.name}` "
                         "travels between located jobs and could do it", model.span_of("job", job.name),
                         notes=[f"{len(placeless)} such job(s): " + ", ".join(j.name for j in placeless[:5])],
                         help="give the job a place (`at = ...`), or use `--method ect`")


def _hint(c: Compiled, warm: Schedule) -> None:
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


class _Progress(cp_model.CpSolverSolutionCallback):
    def __init__(self, report: Callable[[float, float], None], scale: float):
        super().__init__()
        self.report, self.scale, self.started = report, scale, time.perf_counter()

    def on_solution_callback(self) -> None:
        self.report(time.perf_counter() - self.started, self.objective_value * self.scale)


_STATUS = {
    cp_model.OPTIMAL: "optimal",
    cp_model.FEASIBLE: "feasible",
    cp_model.INFEASIBLE: "infeasible",
    cp_model.MODEL_INVALID: "invalid",
    cp_model.UNKNOWN: "unknown",
}


def _scale(criterion: str, tick: float) -> float:
    return tick / WEIGHT_SCALE if criterion == "weighted_completion" else tick


def solve(model: ir.Model, options: Options | None = None) -> Schedule:
    """Solve ``model`` to a schedule; an infeasible model raises :class:`SpdlError` explaining why."""
    options = options or Options()
    started = time.perf_counter()
    c = compile_model(model, options)
    criteria = list(options.objective or model.objective)
    if not c.jobs:
        return Schedule(status="optimal", objective=0.0, makespan=0.0, lower_bound=0.0, tick=c.timing.tick,
                        method="cpsat", duration=options.duration)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = options.workers
    solver.parameters.random_seed = options.seed
    # the time limit covers everything: compiling, the warm start and every stage
    deadline = started + options.time_limit
    status = None
    lower_bound = None
    objective_value = None
    for stage, criterion in enumerate(criteria):
        expr = c.objectives[criterion]
        c.cp.minimize(expr)
        solver.parameters.max_time_in_seconds = max(0.5, (deadline - time.perf_counter()) / (len(criteria) - stage))
        solver.parameters.cp_model_probing_level = 0  # probing costs seconds on circuits and rarely pays here
        callback = _Progress(options.on_solution, _scale(criterion, c.timing.tick)) if options.on_solution and stage == 0 else None
        code = solver.solve(c.cp, callback) if callback else solver.solve(c.cp)
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            if stage == 0:
                status = code
                break
            continue
        value = int(round(solver.objective_value))
        if stage == 0:
            status = code
            objective_value = solver.objective_value * _scale(criterion, c.timing.tick)
            lower_bound = solver.best_objective_bound * _scale(criterion, c.timing.tick)
            solution = _read(c, solver)
        else:
            solution = _read(c, solver)
            if code != cp_model.OPTIMAL:
                status = cp_model.FEASIBLE if status == cp_model.OPTIMAL else status
        if stage < len(criteria) - 1:
            c.cp.add(expr <= value)
            c.cp.clear_hints()
            for var, val in solution["hints"]:
                c.cp.add_hint(var, val)
    if status == cp_model.INFEASIBLE:
        raise explain(model, options)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE) and c.warm is not None and not verify(model, c.warm):
        # out of time before CP-SAT reported anything: the valid warm start is the best schedule known
        return c.warm.model_copy(update={"status": "feasible", "method": "cpsat", "lower_bound": None})
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        raise _error("E605", f"CP-SAT found no schedule within {options.time_limit:g} s (status {_STATUS.get(status, status)})",
                     help="raise --time-limit, or try --method ect for a quick schedule")
    schedule = Schedule(status=_STATUS[status], objective=objective_value, makespan=solution["makespan"],
                        lower_bound=lower_bound, tick=c.timing.tick, jobs=solution["jobs"], method="cpsat",
                        duration=options.duration)
    return schedule


def _read(c: Compiled, solver: cp_model.CpSolver) -> dict:
    timing = c.timing
    entries = []
    hints = []
    for job in c.jobs:
        plan = next(p for p in job.plans if solver.boolean_value(c.plan_var[(job.name, p.name)]))
        keys = operation_keys([op.operation for op in plan.operations])
        robots = {}
        for k, key in enumerate(keys):
            robots[key] = next(r for (jn, pn, kk, r), y in c.assign.items()
                               if jn == job.name and pn == plan.name and kk == k and solver.boolean_value(y))
        s, e = solver.value(c.start[job.name]), solver.value(c.end[job.name])
        entries.append(ScheduledJob(job=job.name, plan=plan.name, start=timing.time(s), end=timing.time(e), robots=robots))
    for var in list(c.start.values()) + list(c.end.values()) + list(c.dur.values()) + [c.makespan]:
        hints.append((var, solver.value(var)))
    for var in list(c.plan_var.values()) + list(c.assign.values()):
        hints.append((var, solver.boolean_value(var)))
    entries.sort(key=lambda e: (e.start, e.job))
    return {"jobs": entries, "makespan": max((e.end for e in entries), default=0.0), "hints": hints}


def explain(model: ir.Model, options: Options) -> SpdlError:
    """Why is the model infeasible? The guarded groups in a minimal-ish conflict, as diagnostics."""
    c = compile_model(model, Options(**{**options.__dict__, "warm_start": False}), explain=True)
    c.cp.add_assumptions([literal for literal, _ in c.groups])
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.max_time_in_seconds = max(5.0, options.time_limit)
    code = solver.solve(c.cp)
    diagnostics = []
    if code == cp_model.INFEASIBLE:
        core = set(solver.sufficient_assumptions_for_infeasibility())
        conflict = [g for literal, g in c.groups if literal.index in core]
        notes = [f"together with: {g.message}" for g in conflict[1:]]
        for i, g in enumerate(conflict):
            diagnostics.append(Diagnostic(g.code, g.message, model.span_of(*g.key) or model.span_of(*g.key[:2]),
                                          notes=notes if i == 0 else [f"in conflict with: {conflict[0].message}"], help=g.help))
    if not diagnostics:
        diagnostics.append(Diagnostic("E604", "the model is infeasible: no schedule satisfies precedence, releases and staffing",
                                      help="check releases, robots down, and the precedence graph"))
    return SpdlError(diagnostics)
