"""The rules of the shared semantics as CP-SAT constraints, one method each (a new rule is one more method,
called from :func:`spdl.cpsat.model.compile_model`); each guarded rule records what to blame (``explain``)."""

from __future__ import annotations

import math

from ortools.sat.python import cp_model

from spdl import ir
from spdl.cpsat.options import Options
from spdl.cpsat.variables import Compiled, Group, Variables, horizon
from spdl.scheduling.schedule import Schedule
from spdl.semantics.instance import Instance, JobSpec, RobotStart

ENERGY_SCALE = 1000


class Constraints:
    """The model's rules over its :class:`~spdl.cpsat.variables.Variables`."""

    def __init__(self, model: ir.Model, instance: Instance, options: Options, explain: bool,
                 warm: Schedule | None, hint_only: bool, robots: list[ir.Robot]):
        self.m, self.inst, self.options, self.explain = model, instance, options, explain
        self.criteria = list(options.objective or model.objective)
        self.robots = robots
        self.specs = instance.jobs
        self.by_name = {s.name: s for s in self.specs}
        limit = horizon(instance, self.specs, self._starts(), self.criteria, warm, hint_only)
        self.c = Compiled(model, cp_model.CpModel(), instance.timing, limit, instance.job_objs, warm=warm,
                          robots=robots)
        self.v = Variables(self.c)
        self.load_terms: list = []
        self.travel_terms: list = []

    def _starts(self) -> list[RobotStart]:
        return [self.inst.robots[i] for i in self.inst.available]

    def guard(self, group: Group) -> cp_model.IntVar:
        """The literal that enforces a guarded rule: an assumption when explaining, else fixed true."""
        literal = self.v.guard(group)
        if not self.explain:
            self.c.cp.add(literal == 1)
        return literal

    # -------------------------------------------------------------- rules
    def jobs(self) -> None:
        """Start, duration, end; one plan; one robot per operation; the duration is the longest operation;
        an optional interval per (job, robot); release, the robot's start state and the deadline."""
        c, cp, inst = self.c, self.c.cp, self.inst
        for spec in self.specs:
            n = spec.name
            s, e, d = self.v.times(n)
            cp.add(s >= spec.release)
            used_by = self._plans(spec)
            for r, ys in used_by.items():
                u = self.v.presence(n, r, ys)
                cp.add(s >= inst.robots[inst.robot_index[r]].free).only_enforce_if(u)
            if spec.deadline is not None:
                g = self.guard(Group("E601", f"job `{n}` cannot meet its deadline", ("job", n, "deadline"),
                                     "move the deadline, or relax what delays this job"))
                cp.add(e <= spec.deadline).only_enforce_if(g)
        makespan = self.v.makespan()
        for spec in self.specs:
            cp.add(makespan >= c.end[spec.name])

    def _plans(self, spec: JobSpec) -> dict[str, list]:
        """Exactly one plan; one robot per operation of the chosen plan, a robot at most once per plan; the
        duration the longest chosen operation. Per robot, the assignments that put it on the job."""
        cp, inst, n = self.c.cp, self.inst, spec.name
        names = [r.name for r in inst.robot_objs]
        plan_vars, op_durations = [], []
        used_by: dict[str, list] = {}
        for plan, slots in zip(spec.plans, spec.slots, strict=True):
            x = self.v.plan(n, plan.name)
            plan_vars.append(x)
            if not all(slots):
                cp.add(x == 0)
                continue
            per_robot_in_plan: dict[str, list] = {}
            for k, (op, slot) in enumerate(zip(plan.operations, slots, strict=True)):
                choices, term = [], []
                for ri in slot:
                    r = names[ri]
                    y = self.v.assignment(n, plan.name, k, r, op.operation)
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
        cp.add_max_equality(self.c.dur[n], op_durations or [0])
        return used_by

    def precedence(self) -> None:
        c = self.c
        for spec in self.specs:
            for p in spec.preds:
                c.cp.add(c.start[spec.name] >= c.end[self.specs[p].name])

    def robot_sequences(self) -> None:
        """No overlap per robot; where travel, continuity, energy or a travel objective matter, a circuit
        over the robot's jobs (node 0: its start) whose arcs carry ``S_next >= E_prev + travel``."""
        c, inst = self.c, self.inst
        continuity_robots = {inst.robot_objs[r].name for a, _, op in inst.continuity
                             for plan, slots in zip(self.specs[a].plans, self.specs[a].slots, strict=True)
                             for o, slot in zip(plan.operations, slots, strict=True) if o.operation == op for r in slot}
        for start in self._starts():
            name, ri = start.name, start.index
            c.cp.add_no_overlap(self.v.intervals[name])
            mine = [s for s in self.specs if (s.name, name) in c.presence]
            needs_travel = any(inst.travel(ri, a, j.start) > 0 for j in mine for a in [start.location] + [i.end for i in mine])
            uses_energy = start.capacity is not None
            if not mine or not (needs_travel or name in continuity_robots or "travel" in self.criteria or uses_energy):
                continue
            index, arcs = self._circuit(start, mine)
            if uses_energy:
                self._energy(start, mine, index, arcs)

    def _circuit(self, start: RobotStart, mine: list[JobSpec]) -> tuple[dict[str, int], dict]:
        """The robot's circuit: from its start (``S >= free + travel`` on the first job) through the jobs it
        does, each arc a travel; the literals are recorded in ``c.arcs`` for continuity and the hint."""
        c, cp, inst, name, ri = self.c, self.c.cp, self.inst, start.name, start.index
        index = {j.name: i + 1 for i, j in enumerate(mine)}
        arcs = {}
        idle = self.v.idle(name)
        literals = [(0, 0, idle)]
        for j in mine:
            u = c.presence[(j.name, name)]
            literals.append((index[j.name], index[j.name], ~u))
            first, last = self.v.ends(name, j.name)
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
                lit = self.v.arc(name, a.name, b.name)
                literals.append((index[a.name], index[b.name], lit))
                arcs[(index[a.name], index[b.name])] = lit
                t = inst.travel(ri, a.end, b.start)
                cp.add(c.start[b.name] >= c.end[a.name] + t).only_enforce_if(lit)
                if t:
                    self.travel_terms.append(t * lit)
        cp.add_circuit(literals)
        c.arcs[name] = {"index": index, "arcs": arcs, "idle": idle}
        return index, arcs

    def _energy(self, start: RobotStart, mine: list[JobSpec], index: dict[str, int], arcs: dict) -> None:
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
        assert start.capacity is not None  # (only robots with a budget)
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
