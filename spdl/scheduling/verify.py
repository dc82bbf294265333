"""The independent schedule checker: is this schedule valid for this model, and if not, why?

It re-derives everything from the IR (durations and travel through
:class:`spdl.semantics.timing.Timing`, with the schedule's own tick and duration
statistic) and knows nothing of how the schedule was made. Every rule of the
shared semantics is checked and every violation listed with the jobs, robots
and times involved.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from spdl import ir
from spdl.scheduling.provenance import foreign_schedule
from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_keys, operation_of, robot_walk
from spdl.semantics.instance import Instance
from spdl.structure import eligible_robots

EPS = 1e-6


@dataclass
class Violation:
    rule: str
    message: str
    jobs: list[str] = field(default_factory=list)
    robots: list[str] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"rule": self.rule, "message": self.message, "jobs": self.jobs, "robots": self.robots, "times": self.times}

    def __str__(self) -> str:
        return f"[{self.rule}] {self.message}"


def verify(model: ir.Model, schedule: Schedule) -> list[Violation]:
    """Every violation of ``schedule`` against ``model``; empty means valid. A schedule evidently
    made for another model gets a ``foreign-schedule`` violation first, then the details."""
    violations = _Verifier(model, schedule).run()
    foreign = foreign_schedule(model, schedule)
    if foreign is not None:
        violations.insert(0, Violation("foreign-schedule", foreign))
    return violations


class _Verifier:
    def __init__(self, model: ir.Model, schedule: Schedule):
        self.m = model
        self.s = schedule
        self.instance = Instance(model, schedule.duration, tick=schedule.tick)
        self.timing = self.instance.timing
        self.tick = self.timing.tick
        self.out: list[Violation] = []
        self.jobs = {j.name: j for j in model.jobs}
        self.robots = {r.name: r for r in model.robots}

    def add(self, rule: str, message: str, jobs=(), robots=(), times=()) -> None:
        self.out.append(Violation(rule, message, list(jobs), list(robots), [round(t, 9) for t in times]))

    def t(self, ticks: int) -> float:
        return ticks * self.tick

    def run(self) -> list[Violation]:
        done = set(self.m.state.jobs_done)
        seen: dict[str, ScheduledJob] = {}
        for entry in self.s.jobs:
            if entry.job not in self.jobs:
                self.add("unknown-job", f"the schedule has unknown job `{entry.job}`", [entry.job])
            elif entry.job in seen:
                self.add("duplicate-job", f"job `{entry.job}` is scheduled twice", [entry.job])
            elif entry.job in done:
                self.add("done-job", f"job `{entry.job}` is already done in the model's state", [entry.job])
            else:
                seen[entry.job] = entry
        for job in self.m.jobs:
            if job.name not in done and job.name not in seen:
                self.add("missing-job", f"job `{job.name}` is not scheduled", [job.name])
        valid: dict[str, tuple[ScheduledJob, ir.Plan, list[str]]] = {}
        for name, entry in seen.items():
            checked = self._job(self.jobs[name], entry)
            if checked is not None:
                valid[name] = checked
        self._precedence(seen)
        self._robots(valid)
        self._continuity(valid)
        self._makespan(seen)
        return self.out

    def _job(self, job: ir.Job, e: ScheduledJob):
        plan = next((p for p in job.plans if p.name == e.plan), None)
        if plan is None:
            self.add("unknown-plan", f"job `{job.name}` has no plan `{e.plan}`", [job.name])
            return None
        keys = operation_keys([op.operation for op in plan.operations])
        if set(e.robots) != set(keys):
            self.add("operations", f"job `{job.name}` plan `{plan.name}` needs robots for {', '.join(keys)}; "
                     f"the schedule gives {', '.join(e.robots) or 'none'}", [job.name])
            return None
        assigned = [e.robots[k] for k in keys]
        ok = True
        if len(set(assigned)) != len(assigned):
            self.add("distinct-robots", f"job `{job.name}` uses one robot for two operations", [job.name], assigned)
            ok = False
        for op, robot in zip(plan.operations, assigned, strict=True):
            if robot not in self.robots:
                self.add("unknown-robot", f"job `{job.name}` uses unknown robot `{robot}`", [job.name], [robot])
                ok = False
                continue
            if self.timing.duration(robot, op.operation) is None:
                self.add("ability", f"robot `{robot}` cannot `{op.operation}` (job `{job.name}`)", [job.name], [robot])
                ok = False
            elif robot not in eligible_robots(self.m, job, op):
                self.add("valid-robot", f"robot `{robot}` is not allowed to `{op.operation}` in job `{job.name}`",
                         [job.name], [robot])
                ok = False
            if not self.instance.robots[self.instance.robot_index[robot]].available:
                self.add("robot-down", f"job `{job.name}` uses robot `{robot}`, which is down", [job.name], [robot])
                ok = False
        if e.start < job.release - EPS:
            self.add("release", f"job `{job.name}` starts at {e.start:g} before its release {job.release:g}",
                     [job.name], times=[e.start, job.release])
        if job.deadline is not None and e.end > job.deadline + EPS:
            self.add("deadline", f"job `{job.name}` ends at {e.end:g}, after its deadline {job.deadline:g}",
                     [job.name], times=[e.end, job.deadline])
        if not ok:
            return None
        expected = self.t(self.timing.plan_duration(job, plan, assigned))
        if abs((e.end - e.start) - expected) > EPS * max(1.0, expected):
            self.add("duration", f"job `{job.name}` lasts {e.end - e.start:g}, but plan `{plan.name}` with "
                     f"{', '.join(assigned)} takes {expected:g}", [job.name], assigned, [e.start, e.end])
        return e, plan, assigned

    def _precedence(self, seen: dict[str, ScheduledJob]) -> None:
        for arc in self.m.precedence:
            a, b = seen.get(arc.source), seen.get(arc.target)
            if a is not None and b is not None and b.start < a.end - EPS:
                self.add("precedence", f"`{arc.target}` starts at {b.start:g} before `{arc.source}` ends at {a.end:g}",
                         [arc.source, arc.target], times=[a.end, b.start])

    def _robots(self, valid) -> None:
        walk = robot_walk(e for e, _, _ in valid.values())
        self.sequences: dict[str, list[ScheduledJob]] = {}
        for robot in dict.fromkeys(r for _, _, assigned in valid.values() for r in assigned):  # (plans' order)
            items = walk[robot]
            sequence = [e for e, _ in items]
            self.sequences[robot] = sequence
            inst = self.instance
            start = inst.robots[inst.robot_index[robot]]
            r = start.index
            where = start.location
            free = self.t(start.free)
            energy_used = 0.0
            for e, key in items:
                op = operation_of(key)
                job = self.jobs[e.job]
                target = inst.locations.id(job.start)
                travel = self.t(inst.travel(r, where, target))
                if e.start < free + travel - EPS:
                    previous = "its start" if where == start.location and free == self.t(start.free) else "its previous job"
                    self.add("overlap" if e.start < free - EPS else "travel",
                             f"robot `{robot}` cannot start `{e.job}` at {e.start:g}: free at {free:g} after {previous}"
                             + (f", plus {travel:g} travel" if travel else ""),
                             [e.job], [robot], [free, e.start])
                energy_used += inst.travel_energy(r, where, target) + inst.op_energy(r, op)
                free = max(free, e.end)
                if job.end is not None:
                    where = inst.locations.id(job.end)
            capacity = start.capacity
            if capacity is not None and energy_used > capacity + EPS:
                self.add("energy", f"robot `{robot}` uses {energy_used:g} energy, more than its {capacity:g}", [], [robot])

    def _continuity(self, valid) -> None:
        for c in self.m.continuity:
            if c.source not in valid or c.target not in valid:
                continue
            a, plan_a, robots_a = valid[c.source]
            b, plan_b, robots_b = valid[c.target]
            holders = {r for op, r in zip(plan_a.operations, robots_a, strict=True) if op.operation == c.operation}
            receivers = {r for op, r in zip(plan_b.operations, robots_b, strict=True) if op.operation == c.operation}
            for robot in sorted(holders):
                if robot not in receivers:
                    self.add("continuity", f"robot `{robot}` does `{c.operation}` in `{c.source}` but not in `{c.target}`",
                             [c.source, c.target], [robot])
                    continue
                sequence = [e.job for e in self.sequences.get(robot, [])]
                i = sequence.index(c.source)
                if i + 1 >= len(sequence) or sequence[i + 1] != c.target:
                    between = sequence[i + 1] if i + 1 < len(sequence) else None
                    self.add("continuity", f"robot `{robot}` must go from `{c.source}` straight to `{c.target}`"
                             + (f", but does `{between}` in between" if between else ""),
                             [c.source, c.target] + ([between] if between else []), [robot])

    def _makespan(self, seen: dict[str, ScheduledJob]) -> None:
        if self.s.makespan is None or not seen:
            return
        actual = max(e.end for e in seen.values())
        if abs(actual - self.s.makespan) > EPS * max(1.0, actual):
            self.add("makespan", f"the schedule reports makespan {self.s.makespan:g}, but its last job ends at {actual:g}",
                     times=[self.s.makespan, actual])
