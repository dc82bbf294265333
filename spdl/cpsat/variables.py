"""The CP-SAT model's variables: each job's start, duration and end, its plan and assignment literals, a
robot's presence on a job with its optional interval, the circuits' arc literals and the guards; the horizon
that bounds the times; and the hint that gives every variable a warm start's value.

The variables are made in the order the rules ask for them (:mod:`spdl.cpsat.constraints`), each with its
defining equality (``E = S + D``, ``u = sum(assignments)``), so the model's proto is the same whatever module
names them."""

from __future__ import annotations

from dataclasses import dataclass, field

from ortools.sat.python import cp_model

from spdl import ir
from spdl.scheduling.schedule import Schedule, operation_keys
from spdl.semantics.instance import Instance, JobSpec, RobotStart
from spdl.semantics.timing import Timing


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


class Variables:
    """Makes the variables of ``c`` and records them there (and each robot's intervals, for its no-overlap)."""

    def __init__(self, c: Compiled):
        self.c, self.cp = c, c.cp
        self.intervals: dict[str, list] = {r.name: [] for r in c.robots}

    def times(self, job: str) -> tuple[cp_model.IntVar, cp_model.IntVar, cp_model.IntVar]:
        """The job's start ``S``, end ``E`` and duration ``D`` in ``[0, horizon]``, with ``E = S + D``."""
        c, cp, horizon = self.c, self.cp, self.c.horizon
        s = cp.new_int_var(0, horizon, f"S[{job}]")
        e = cp.new_int_var(0, horizon, f"E[{job}]")
        d = cp.new_int_var(0, horizon, f"D[{job}]")
        cp.add(e == s + d)
        c.start[job], c.end[job], c.dur[job] = s, e, d
        return s, e, d

    def plan(self, job: str, plan: str) -> cp_model.IntVar:
        """True iff the job runs ``plan``."""
        x = self.cp.new_bool_var(f"plan[{job}][{plan}]")
        self.c.plan_var[(job, plan)] = x
        return x

    def assignment(self, job: str, plan: str, k: int, robot: str, operation: str) -> cp_model.IntVar:
        """True iff ``robot`` does the ``k``-th operation of the job's ``plan``."""
        y = self.cp.new_bool_var(f"y[{job}][{plan}][{k}][{robot}]")
        self.c.assign[(job, plan, k, robot)] = y
        self.c.doing.setdefault((job, robot, operation), []).append(y)
        return y

    def presence(self, job: str, robot: str, assignments: list) -> cp_model.IntVar:
        """True iff ``robot`` works on the job (the sum of its assignments there), and its optional interval."""
        c, cp = self.c, self.cp
        u = cp.new_bool_var(f"u[{job}][{robot}]")
        cp.add(u == sum(assignments))
        c.presence[(job, robot)] = u
        self.intervals[robot].append(cp.new_optional_interval_var(c.start[job], c.dur[job], c.end[job], u,
                                                                  f"iv[{job}][{robot}]"))
        return u

    def makespan(self) -> cp_model.IntVar:
        self.c.makespan = self.cp.new_int_var(0, self.c.horizon, "makespan")
        return self.c.makespan

    def guard(self, group: Group) -> cp_model.IntVar:
        """The assumption literal of a guarded rule, recorded with what to blame."""
        literal = self.cp.new_bool_var(f"guard:{group.code}:{':'.join(map(str, group.key))}")
        self.c.groups.append((literal, group))
        return literal

    def idle(self, robot: str) -> cp_model.IntVar:
        """The circuit's self-loop on the robot's start node: it does no job."""
        return self.cp.new_bool_var(f"idle[{robot}]")

    def ends(self, robot: str, job: str) -> tuple[cp_model.IntVar, cp_model.IntVar]:
        """The circuit's arcs start -> job (its first job) and job -> start (its last)."""
        return self.cp.new_bool_var(f"first[{robot}][{job}]"), self.cp.new_bool_var(f"last[{robot}][{job}]")

    def arc(self, robot: str, a: str, b: str) -> cp_model.IntVar:
        """True iff the robot goes straight from job ``a`` to job ``b``."""
        return self.cp.new_bool_var(f"arc[{robot}][{a}->{b}]")


def horizon(instance: Instance, specs: list[JobSpec], starts: list[RobotStart], criteria: list[str],
            warm: Schedule | None, hint_only: bool) -> int:
    """The latest tick any time may take. For a makespan objective where a robot travels, a warm start that
    keeps every rule bounds the optimum: its makespan. Otherwise the safe sum: the latest release or robot
    start, plus per job its longest duration (and, where robots travel, its longest travel there)."""
    travels = any(instance.travels(r.index) for r in starts)
    if warm is not None and criteria[0] == "makespan" and not hint_only and travels:
        # the safe sum below asks for travel from every job's end to every job's start (752,000 travels at
        # 500 jobs: a third of the compile time). Without travel the sum is cheap, and CP-SAT proves job shops
        # faster in its wider domains than in the warm start's (la19, 5 seeds: median 4.0 s against 4.9 s;
        # docs/benchmarks.md)
        return instance.timing.ticks(warm.makespan)  # type: ignore[arg-type]
    safe = max([s.release for s in specs] + [instance.robots[r.index].free for r in starts] + [0])
    ends = list(dict.fromkeys(s.end for s in specs))
    for spec in specs:
        longest = max((instance.duration(r, op) + (spec.carry[r] if spec.carry else 0)  # type: ignore[operator]
                       for plan, slots in zip(spec.plans, spec.slots, strict=True)
                       for op, slot in zip((o.operation for o in plan.operations), slots, strict=True)
                       for r in slot), default=0)
        travel = max((instance.travel(r.index, a, spec.start) for r in starts
                      for a in [r.location, *ends]), default=0) if travels else 0
        safe += longest + travel
    return safe


def hint(c: Compiled, warm: Schedule) -> None:
    """Hint every variable of ``c`` with the schedule ``warm`` (its plans, robots, times, sequences)."""
    cp, timing = c.cp, c.timing
    by_job = warm.by_job()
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
        working = {r for _, _, r in chosen}
        for (jn, r), u in c.presence.items():
            if jn == job.name:
                cp.add_hint(u, r in working)
    assert c.makespan is not None and warm.makespan is not None  # (a compiled model; a verified warm start)
    cp.add_hint(c.makespan, timing.ticks(warm.makespan))
    walk = warm.robot_jobs()
    for robot, info in c.arcs.items():
        sequence = [e.job for e in walk.get(robot, [])]
        taken = set()
        index = info["index"]
        nodes = [0] + [index[n] for n in sequence] + [0]
        if len(nodes) > 2:
            taken = set(zip(nodes, nodes[1:], strict=False))
        for arc, lit in info["arcs"].items():
            cp.add_hint(lit, arc in taken)
        cp.add_hint(info["idle"], not sequence)
