"""The CP-SAT model's variables: each job's start, duration and end, its plan and assignment literals, a
robot's presence on a job with its optional interval, the circuits' arc literals and the guards; the horizon
that bounds the times; and the hint that gives every variable a warm start's value.

The variables are made in the order the rules ask for them (:mod:`spdl.cpsat.constraints`), each with its
defining equality (``E = S + D``, ``u = sum(assignments)``), so the model's proto is the same whatever module
names them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from spdl import ir
from spdl.scheduling.schedule import Schedule, operation_keys, operation_of
from spdl.semantics.instance import Instance, JobSpec, RobotStart
from spdl.semantics.timing import Timing

#: the name of a robot's start node where a literal is keyed by job names (``Compiled.both``: the first arc's
#: setup from the robot's tool); no job is named so
START = ""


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
    holding: dict = field(default_factory=dict)  # (job, robot, operation) -> bool: sum(doing), for its ability's uses
    does: dict = field(default_factory=dict)  # (job, robot, operation) -> bool: sum(doing), for a setup after or before
    #: (robot, job a, operation there, job b, operation there) -> bool: the arc a -> b taken between those operations
    both: dict = field(default_factory=dict)
    windows: dict = field(default_factory=dict)  # job -> [(bool, first, last)]: the job runs in that window
    lead_in: dict = field(default_factory=dict)  # (job, robot) -> (travel_in, S - travel_in, E - S + travel_in)
    taken_for: dict = field(default_factory=dict)  # job -> horizon + 1 - S: the length of its take of a stock
    tardy: dict = field(default_factory=dict)  # job -> its tardiness (at least max(0, E - due)), when an objective asks
    late: dict = field(default_factory=dict)  # job -> bool, true when it may end after its due date
    max_tardy: cp_model.IntVar | None = None
    makespan: cp_model.IntVar | None = None
    objectives: dict = field(default_factory=dict)
    groups: list[tuple[cp_model.IntVar, Group]] = field(default_factory=list)
    warm: Schedule | None = None
    #: whether ``warm`` keeps every rule (else it is a hint only)
    warm_valid: bool = False
    #: the robots available to the schedule (not down)
    robots: list[ir.Robot] = field(default_factory=list)
    #: (job, plan) -> groups of alike operation positions: one assignment literal per robot, keyed at the first
    alike: dict = field(default_factory=dict)
    #: robot -> its visits to chargers (:class:`spdl.cpsat.charging.RobotVisits`), for robots that may charge
    visits: dict = field(default_factory=dict)
    #: the rules of execution the model was built from (the hint reads its changeovers and energies)
    instance: Instance | None = None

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
            "charge_visits": sum(len(v.slots) for v in self.visits.values()),
        }


class Variables:
    """Makes the variables of ``c`` and records them there (and each robot's intervals, for its no-overlap)."""

    def __init__(self, c: Compiled):
        self.c, self.cp = c, c.cp
        self.intervals: dict[str, list] = {r.name: [] for r in c.robots}
        #: the optional interval of each (job, robot) and the fixed one of each job that holds a resource
        self.interval_of: dict[tuple[str, str], cp_model.IntervalVar] = {}
        self.job_intervals: dict[object, cp_model.IntervalVar] = {}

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
        interval = cp.new_optional_interval_var(c.start[job], c.dur[job], c.end[job], u, f"iv[{job}][{robot}]")
        self.intervals[robot].append(interval)
        self.interval_of[(job, robot)] = interval
        return u

    def job_interval(self, job: str) -> cp_model.IntervalVar:
        """The job's interval ``[S, E)`` (what it holds of a resource, it holds over this)."""
        found = self.job_intervals.get(job)
        if found is None:
            c = self.c
            found = self.job_intervals[job] = self.cp.new_interval_var(c.start[job], c.dur[job], c.end[job], f"job[{job}]")
        return found

    def plan_interval(self, job: str, plan: str, length: int | None) -> cp_model.IntervalVar:
        """The job's interval ``[S, E)`` present iff it runs ``plan`` (what the plan holds of a resource, it holds
        over this); ``length``: the plan's fixed length (a plan with no operations lasts its floor), else ``D``."""
        c, key = self.c, ("plan", job, plan)
        found = self.job_intervals.get(key)
        if found is None:
            x, name = c.plan_var[(job, plan)], f"plan_iv[{job}][{plan}]"
            found = self.job_intervals[key] = (
                self.cp.new_optional_fixed_size_interval_var(c.start[job], length, x, name) if length is not None
                else self.cp.new_optional_interval_var(c.start[job], c.dur[job], c.end[job], x, name))
        return found

    def holding(self, job: str, robot: str, operation: str, doing: list) -> cp_model.IntervalVar:
        """True iff ``robot`` does ``operation`` in the job (it then holds what its ability uses), and the
        optional interval ``[S, E)`` over which it holds it."""
        c, cp = self.c, self.cp
        h = cp.new_bool_var(f"hold[{job}][{robot}][{operation}]")
        cp.add(h == sum(doing))
        c.holding[(job, robot, operation)] = h
        return cp.new_optional_interval_var(c.start[job], c.dur[job], c.end[job], h, f"held[{job}][{robot}][{operation}]")

    def does(self, job: str, robot: str, operation: str) -> cp_model.IntVar:
        """True iff ``robot`` does ``operation`` in the job (its one assignment literal, or their sum)."""
        c = self.c
        doing = c.doing[(job, robot, operation)]
        if len(doing) == 1:
            return doing[0]
        found = c.does.get((job, robot, operation))
        if found is None:
            found = c.does[(job, robot, operation)] = self.cp.new_bool_var(f"does[{job}][{robot}][{operation}]")
            self.cp.add(found == sum(doing))
        return found

    def both(self, robot: str, a: str, before: str, b: str, after: str, literals: list) -> cp_model.IntVar:
        """True iff every one of ``literals`` is (the arc ``a -> b`` and the robot's operations in them)."""
        c, cp = self.c, self.cp
        key = (robot, a, before, b, after)
        found = c.both.get(key)
        if found is None:
            found = c.both[key] = cp.new_bool_var(f"both[{robot}][{a}:{before}->{b}:{after}]")
            cp.add_bool_or([found, *(~x for x in literals)])
            for x in literals:
                cp.add_implication(found, x)
        return found

    def taking(self, job: str) -> cp_model.IntervalVar:
        """The interval from the job's start to the end of time (``horizon + 1``): what it takes of a stock
        is gone from then on."""
        c, end = self.c, self.c.horizon + 1
        found = self.job_intervals.get(("taking", job))
        if found is None:
            size = self.cp.new_int_var(1, end, f"taken_for[{job}]")
            c.taken_for[job] = size
            found = self.job_intervals[("taking", job)] = self.cp.new_interval_var(c.start[job], size, end, f"taking[{job}]")
        return found

    def plan_taking(self, job: str, plan: str) -> cp_model.IntervalVar:
        """The interval from the job's start to the end of time, present iff it runs ``plan`` (what the plan takes
        of a stock, beside the job's own take)."""
        c, key = self.c, ("plan taking", job, plan)
        found = self.job_intervals.get(key)
        if found is None:
            self.taking(job)  # (its size, the length of the take)
            found = self.job_intervals[key] = self.cp.new_optional_interval_var(
                c.start[job], c.taken_for[job], c.horizon + 1, c.plan_var[(job, plan)], f"plan_taking[{job}][{plan}]")
        return found

    def window(self, job: str, first: int, last: int) -> cp_model.IntVar:
        """True iff the job runs within the window ``[first, last]``."""
        w = self.cp.new_bool_var(f"window[{job}][{first},{last}]")
        self.c.windows.setdefault(job, []).append((w, first, last))
        return w

    def lead_in(self, job: str, robot: str, into: list[tuple[list, int]]) -> cp_model.IntervalVar:
        """The robot's optional interval on the job widened by its changeover there: ``[S - travel_in, E)``, with
        ``travel_in`` the changeover of the circuit's arc taken into the job (``into``: per arc its literal and
        least changeover, exactly one taken when the robot does the job, none when not; then per setup above
        that least the literals that select it, and its changeover, which ``travel_in`` is at least)."""
        c = self.c
        lead = self._lead(f"{job}][{robot}", c.start[job], c.end[job], c.presence[(job, robot)], into)
        if lead is None:
            return self.interval_of[(job, robot)]
        c.lead_in[(job, robot)] = lead[:3]
        return lead[3]

    def visit_lead_in(self, robot: str, slot) -> cp_model.IntervalVar:
        """A visit's interval widened by the travel into it, ``[S - travel_in, E)`` (as :meth:`lead_in`)."""
        lead = self._lead(f"{robot}][charge {slot.k}", slot.start, slot.end, slot.used, slot.into)
        if lead is None:
            return slot.interval
        slot.lead = lead[:3]
        return lead[3]

    def _lead(self, key: str, start, end, present, into: list[tuple[list, int]]):
        """``(travel_in, lead, size, interval)`` of :meth:`lead_in`; ``None`` when every way in takes no time."""
        c, cp = self.c, self.cp
        longest = max((t for _, t in into), default=0)
        if not longest:
            return None
        travel_in = cp.new_int_var(0, longest, f"travel_in[{key}]")
        if all(len(literals) == 1 for literals, _ in into):
            cp.add(travel_in == sum(t * literals[0] for literals, t in into if t))
        else:  # (a wider lead-in only narrows the robot's room: at least the changeover taken is exact enough)
            for literals, t in into:
                if t:
                    cp.add(travel_in >= t).only_enforce_if(literals)
        lead = cp.new_int_var(-longest, c.horizon, f"lead[{key}]")
        cp.add(lead == start - travel_in)
        size = cp.new_int_var(0, c.horizon + longest, f"lead_size[{key}]")
        cp.add(size == end - lead)
        return travel_in, lead, size, cp.new_optional_interval_var(lead, size, end, present, f"lead_iv[{key}]")

    def visit(self, robot: str, k: int, longest: int):
        """The ``k``-th visit slot of a robot to a charger: start, duration (at most ``longest``), end, whether it
        is used, and its optional interval (the robot's no-overlap)."""
        cp, horizon = self.cp, self.c.horizon
        s = cp.new_int_var(0, horizon, f"Sv[{robot}][{k}]")
        d = cp.new_int_var(0, longest, f"Dv[{robot}][{k}]")
        e = cp.new_int_var(0, horizon, f"Ev[{robot}][{k}]")
        cp.add(e == s + d)
        used = cp.new_bool_var(f"visit[{robot}][{k}]")
        return s, d, e, used, cp.new_optional_interval_var(s, d, e, used, f"visit_iv[{robot}][{k}]")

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
            warm: Schedule | None, hint_only: bool, visits: dict[int, int] | None = None) -> int:
    """The latest tick any time may take. For a makespan objective where a robot travels, a warm start that
    keeps every rule bounds the optimum: its makespan (not where a robot may charge: the model's visits, fewer
    perhaps and counted in rounded energy, might not reach it; nor where a robot starts with a tool). Otherwise the safe sum: the latest fixed time a
    job may have to wait for (a release, a robot's start, a window's opening, a delivery, the end of an
    unavailable period), plus per job its longest duration (its own ``duration`` included) and, where robots
    travel or have setups, its longest changeover there, plus per visit slot of a robot (``visits``: robot
    index -> slots) its longest charge, the longest way to a charger and the longest changeover from one.

    Why it is safe: shift a feasible schedule's jobs and charges left while they stay feasible. Each then starts
    at such a fixed time (plus, after an unavailable period, its travel in), or at the end of a job or charge
    before it (plus travel): a predecessor, its robot's previous job or charge, a job whose end frees a
    renewable resource (a stock rises only at deliveries), or a charge whose end frees a charger. Following
    that chain back to a fixed time, every time is at most the latest fixed time plus every job's and visit's
    longest duration and changeover."""
    visits = visits or {}
    travels = any(instance.travels(r.index) for r in starts)
    changes = travels or instance.uses_setups
    # (not with resources: their amounts may be rounded safely, so the checker's warm start may not fit the model)
    # (nor where a robot's start tool sets up its first job: a warm start from before tools were followed skips it)
    tooled = instance.uses_setups and any(instance.robots[r.index].tool is not None for r in starts)
    if warm is not None and criteria[0] == "makespan" and not hint_only and travels and not instance.uses_resources \
            and not visits and not tooled:
        # the safe sum below asks for travel from every job's end to every job's start (752,000 travels at
        # 500 jobs: a third of the compile time). Without travel the sum is cheap, and CP-SAT proves job shops
        # faster in its wider domains than in the warm start's (la19, 5 seeds: median 4.0 s against 4.9 s;
        # docs/benchmarks.md)
        return instance.timing.ticks(warm.makespan)  # type: ignore[arg-type]
    fixed = [s.release for s in specs] + [instance.robots[r.index].free for r in starts]
    fixed += [first for s in specs for first, _ in s.windows]
    fixed += [t for res in instance.resources for t, _ in res.deliveries]
    fixed += [hi for r in starts for _, hi in instance.robots[r.index].unavailable]
    # (what a snapshot's work in progress holds: its end frees a resource or a place at a charger)
    fixed += [end for res in instance.resources for _, _, end in res.held]
    fixed += [end for ch in instance.chargers for _, end in ch.busy]
    safe = max([*fixed, 0])
    ends = list(dict.fromkeys(s.end for s in specs))
    docks = list(dict.fromkeys(ch.location for ch in instance.chargers))
    for spec in specs:
        longest = max((instance.duration(r, op) + (spec.carry[r] if spec.carry else 0)  # type: ignore[operator]
                       for plan, slots in zip(spec.plans, spec.slots, strict=True)
                       for op, slot in zip((o.operation for o in plan.operations), slots, strict=True)
                       for r in slot), default=0)
        longest = max(longest, spec.floor, *spec.floors)
        travel = max((_longest_changeover(instance, r.index, a, spec.start) for r in starts
                      for a in [r.location, *ends]), default=0) if changes else 0
        safe += longest + travel
    for r in starts:
        if not visits.get(r.index):
            continue
        chargers = instance.chargers_for(r.index)
        # (the longest visit worth planning: spdl.cpsat.charging.visit_ticks)
        charge = max(ch.time if ch.rate is None else max(1, instance.charge_ticks(r.index, ch, 0.0)) for ch in chargers)
        places = [r.location, *ends, *docks]
        way_in = max(instance.travel(r.index, a, ch.location) for a in places for ch in chargers)
        way_out = max((_longest_changeover(instance, r.index, ch.location, s.start) for ch in chargers for s in specs),
                      default=0)
        safe += visits[r.index] * (charge + way_in + way_out)
    return safe


def held_spans(spans: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    """What a snapshot's work in progress holds, ``(start tick, end tick, amount)``, clipped at the schedule's
    start (tick 0, the model's time origin: the Instance's ticks are absolute); those over by then are gone."""
    return [(max(0, a), b, q) for a, b, q in spans if b > max(0, a) and q > 0]


def peak_load(spans: list[tuple[int, int, int]]) -> tuple[int, int]:
    """The most ``spans`` (``(start, end, amount)``, half-open) hold at once and the first tick they do."""
    events = sorted([(a, q) for a, _, q in spans] + [(b, -q) for _, b, q in spans])  # (ends first at a tick)
    level = most = 0
    when = 0
    for tick, change in events:
        level += change
        if level > most:
            most, when = level, tick
    return most, when


def _longest_changeover(instance: Instance, robot: int, a: int, b: int) -> int:
    """At least :meth:`Instance.changeover` from ``a`` to ``b`` whatever the operations: the travel, or the
    robot's longest setup by way of its tool station."""
    travel = instance.travel(robot, a, b)
    longest = max((instance.setup(robot, s.before, s.after) for s in instance.robot_objs[robot].setups), default=0)
    if not longest:
        return travel
    station = instance.tool_stations[robot]
    via = travel if station is None else instance.travel(robot, a, station) + instance.travel(robot, station, b)
    return max(travel, via + longest)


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
        robots = [entry.robots[key] for key in keys]
        first = {k: ks[0] for ks in c.alike.get((job.name, plan.name), ()) for k in ks}  # a group's literal is its first's
        chosen = {(plan.name, first.get(k, k), robots[k]) for k in range(len(keys))}
        for (jn, pn, k, r), y in c.assign.items():
            if jn == job.name:
                cp.add_hint(y, (pn, k, r) in chosen)
        working = {r for _, _, r in chosen}
        for (jn, r), u in c.presence.items():
            if jn == job.name:
                cp.add_hint(u, r in working)
        done = {(r, plan.operations[k].operation) for _, k, r in chosen}
        for (jn, r, op), h in c.holding.items():
            if jn == job.name:
                cp.add_hint(h, (r, op) in done)
        inside = next((i for i, (_, first, last) in enumerate(c.windows.get(job.name, [])) if first <= s and e <= last), None)
        for i, (w, _, _) in enumerate(c.windows.get(job.name, [])):
            cp.add_hint(w, i == inside)
        if job.name in c.taken_for:
            cp.add_hint(c.taken_for[job.name], c.horizon + 1 - s)
        _hint_due(c, job, e)
    assert c.makespan is not None and warm.makespan is not None  # (a compiled model; a verified warm start)
    cp.add_hint(c.makespan, timing.ticks(warm.makespan))
    if c.max_tardy is not None:
        cp.add_hint(c.max_tardy, max((_tardiness(c, j, timing.ticks(by_job[j.name].end)) for j in c.jobs), default=0))
    for (jn, r, op), z in c.does.items():
        entry = by_job[jn]
        cp.add_hint(z, any(robot == r and operation_of(key) == op for key, robot in entry.robots.items()))
    walk = warm.robot_walk()
    charges = warm.robot_charges()
    for robot, info in c.arcs.items():
        sequence = list(dict.fromkeys(e.job for e, _ in walk.get(robot, [])))
        doing = {e.job: operation_of(key) for e, key in walk.get(robot, [])}
        index = info["index"]
        visits = c.visits.get(robot)
        planned = _hinted_charges(c, robot, charges.get(robot, []))
        # the robot's timeline: its jobs and charges in start order (a charge after its last job is none)
        timeline: list[tuple[str, Any]] = [item for *_, item in sorted(
            [(by_job[n].start, by_job[n].end, 1, ("job", n)) for n in sequence]
            + [(ch.start, ch.end, 0, ("charge", k)) for k, (ch, _) in enumerate(planned)])]
        while timeline and timeline[-1][0] == "charge":
            timeline.pop()
        nodes, carried = [0], info["tool"]
        before: dict[int, object] = {}  # node -> what the changeover into it is from (an operation, a tool)
        tools: dict[int, str | None] = {}  # slot -> the tool it carries
        for kind, what in timeline:
            if kind == "job":
                node = index[what]
                before[node] = carried
                carried = doing[what]
            else:
                assert visits is not None  # (a charge is planned only for a robot with visits)
                node = visits.slots[what].node[planned[what][1].index]
                tools[what] = carried
            nodes.append(node)
        nodes.append(0)
        taken = set(zip(nodes, nodes[1:], strict=False)) if len(nodes) > 2 else set()
        for arc, lit in info["arcs"].items():
            cp.add_hint(lit, arc in taken)
        cp.add_hint(info["idle"], not sequence)
        # the changeover into each node: the arc's least, or a setup above it from what came before
        job_at = {i: n for n, i in index.items()}
        into = {b: info["setups"].get((a, b), {}).get((before.get(b), doing.get(job_at.get(b, ""), "")),
                                                     info["travel"][(a, b)]) for a, b in taken if b}
        for (r, a, op_a, b, op_b), z in c.both.items():
            if r == robot:
                first = a == START
                ia = 0 if first else index[a]
                was = str(info["tool"]) if first else doing.get(a)
                cp.add_hint(z, (ia, index[b]) in taken and was == op_a and doing.get(b) == op_b)
        for n in index:
            lead = c.lead_in.get((n, robot))
            if lead is not None:
                travel_in, start, size = lead
                t = into.get(index[n], 0)
                s, e = timing.ticks(by_job[n].start), timing.ticks(by_job[n].end)
                cp.add_hint(travel_in, t)
                cp.add_hint(start, s - t)
                cp.add_hint(size, e - s + t)
        if visits is not None:  # (the visits hint themselves: spdl.cpsat.charging builds on this module)
            visits.hint(c, planned, timeline, tools, doing, into, taken, index)


def _hinted_charges(c: Compiled, robot: str, charges: list) -> list:
    """The warm start's charges of ``robot`` the model can say, as ``(charge, charger spec)`` in start order:
    none when it has more than the robot's visit slots or one at a charger it may not use (the hint is then
    its jobs alone)."""
    visits = c.visits.get(robot)
    inst = c.instance
    if visits is None or inst is None or not charges or len(charges) > len(visits.slots):
        return []
    usable = {ch.name: ch for ch in visits.chargers}
    if any(ch.charger not in usable for ch in charges):
        return []
    return [(ch, usable[ch.charger]) for ch in charges]


def _tardiness(c: Compiled, job: ir.Job, end: int) -> int:
    """Ticks the job ends after its due date (0 without one)."""
    return 0 if job.due is None else max(0, end - c.timing.latest(job.due))


def _hint_due(c: Compiled, job: ir.Job, end: int) -> None:
    if job.name in c.tardy:
        c.cp.add_hint(c.tardy[job.name], _tardiness(c, job, end))
    if job.name in c.late:
        c.cp.add_hint(c.late[job.name], _tardiness(c, job, end) > 0)
