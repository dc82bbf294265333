"""The discrete-event simulator behind :class:`spdl.gym.AssemblyEnv` (no Gymnasium in here).

It executes the shared semantics of spdl (:mod:`spdl.semantics.timing`) one decision at a
time, with the information an online scheduler has:

* time is an integer number of ticks; decisions take no time, :meth:`Simulator.advance_to`
  moves the clock;
* a decision assigns a *visible* job, one of its plans and distinct idle robots;
  the robots travel from where they are (``Timing.travel``, rounded up), the job
  starts when the last of them arrives (and not before its release), lasts its
  longest operation, and releases all its robots together at its end, at the
  job's end location;
* the visible queue is the first ``visible`` unassigned jobs, in arrival order,
  whose predecessors are done;
* durations are sampled per operation from the model's distributions (minor
  failures add a sampled delay, a major failure restarts the operation), or fixed
  to a statistic of them (``mean``, ``pNN``), in which case they equal ``Timing``'s.

Everything here is plain Python on small lists: the environment is meant to be a
small share of an RL learner's time (``bench/env.py`` measures it).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_keys
from spdl.semantics.timing import Timing
from spdl.structure import eligible_robots, precedence_graph

#: assignments enumerated per job for the worst case ``t_jw`` of the expanded reward
MAX_ENUMERATED = 2000
#: attempts of one operation before a run of major failures is cut short
MAX_ATTEMPTS = 1000


@dataclass(slots=True)
class Option:
    """One way to do a job: a plan and one distinct robot per operation."""

    plan: int
    robots: tuple[int, ...]
    ops: tuple[str, ...]
    #: bit ``r`` set for every robot used
    bits: int
    #: the projected duration in ticks (``Timing.plan_duration`` with the statistic)
    duration: int


@dataclass(slots=True)
class JobSpec:
    """The static part of a job of the current project."""

    index: int
    name: str
    type: int | None
    start: int | None  # location id
    end: int | None
    release: int
    plans: list[ir.Plan]
    #: every option (up to :data:`MAX_ENUMERATED`); the action space shows the first ``max_options``
    options: list[Option]
    preds: list[int] = field(default_factory=list)
    succs: list[int] = field(default_factory=list)
    #: (operation, carriers bitmask) of continuity arcs leaving this job, by target index
    continuity: list[tuple[int, str]] = field(default_factory=list)
    #: ability ticks sampled per (robot, op) are increased by this per robot (carrying in a move job)
    carry: tuple[int, ...] = ()


@dataclass
class Completion:
    job: int
    end: int
    t0: int


@dataclass
class Assignment:
    job: int
    option: Option
    now: int
    start: int
    end: int
    #: the projected end (statistic durations)
    projected_end: int
    #: worst projected completion over every capable assignment, in ticks from ``now`` (eq. 6)
    worst: int
    #: projected completion of the chosen assignment, in ticks from ``now`` (eq. 6)
    projected: int


@dataclass
class Advance:
    """What happened while the clock moved."""

    ticks: int = 0
    completed: list[Completion] = field(default_factory=list)
    #: sum over the ticks left behind of sum over the visible queue of (t - t0_i)
    queue_charge: int = 0


def _deterministic(ability: ir.Ability) -> bool:
    if not ability.duration.is_deterministic or ability.major:
        return False
    minor = ability.minor
    return minor is None or minor.probability == 0 or (minor.probability == 1 and minor.delay.is_deterministic)


class Simulator:
    """The state of one project being executed; reused across episodes (:meth:`load`)."""

    def __init__(self, model: ir.Model, durations: str = "sample", travel: bool = True):
        self.base = model
        if not travel:
            model = model.model_copy(deep=True)
            for robot in model.robots:
                robot.speed = None
        self.model = model
        self.sampled = durations == "sample"
        self.timing = Timing(model, "mean" if self.sampled else durations)
        self.tick = self.timing.tick
        self.robots = list(model.robots)
        self.robot_index = {r.name: i for i, r in enumerate(self.robots)}
        self.n_robots = len(self.robots)
        state = model.state.robots
        self.down0 = [not state.get(r.name, ir.RobotState()).available for r in self.robots]
        self.busy0 = [self.timing.ticks(state.get(r.name, ir.RobotState()).busy_until) for r in self.robots]
        # locations get integer ids; travel and distance are cached per id pair
        self._loc_ids: dict[tuple, int] = {}
        self.locations: list[ir.Location | None] = []
        self.loc_none = self.location_id(None)
        self.loc0 = [self.location_id(state[r.name].location if r.name in state and state[r.name].location else r.location)
                     for r in self.robots]
        self._travel: dict[tuple[int, int, int], int] = {}
        self._distance: dict[tuple[int, int], float] = {}
        # durations per (robot, operation): a constant or a sampler
        self.fixed: dict[tuple[int, str], int] = {}
        self.samplers: dict[tuple[int, str], ir.Ability] = {}
        for i, robot in enumerate(self.robots):
            for ability in robot.abilities:
                ticks = self.timing.duration(robot.name, ability.operation)
                self.fixed[(i, ability.operation)] = ticks
                if self.sampled and not _deterministic(ability):
                    self.samplers[(i, ability.operation)] = ability
        self.deterministic = not self.samplers
        self.capacity = []
        for r in self.robots:
            rs = state.get(r.name)
            self.capacity.append(rs.energy if rs is not None and rs.energy is not None else r.energy_capacity)
        self.uses_energy = any(c is not None for c in self.capacity)
        self._option_cache: dict = {}
        self.jobs: list[JobSpec] = []
        self.visible_size = 1
        self.rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ locations
    def location_id(self, loc: ir.Location | None) -> int:
        key = None if loc is None else (loc.point, tuple(loc.coords))
        found = self._loc_ids.get(key)
        if found is None:
            found = self._loc_ids[key] = len(self.locations)
            self.locations.append(loc)
        return found

    def coords_id(self, coords: tuple[float, ...]) -> int:
        """The id of a location given by coordinates only (a sampled scenario job)."""
        found = self._loc_ids.get((None, coords))
        return found if found is not None else self.location_id(ir.Location(coords=coords))

    def travel(self, r: int, a: int, b: int) -> int:
        key = (r, a, b)
        t = self._travel.get(key)
        if t is None:
            if len(self._travel) > 500_000:
                self._travel.clear()
            # Timing.travel, on the cached distance: ceil(max(0, d - reach) / speed / tick)
            robot = self.robots[r]
            if robot.speed is None:
                t = 0
            else:
                d = max(0.0, self.distance(a, b) - robot.reach)
                if d == 0:
                    t = 0
                elif robot.speed <= 0:
                    raise ValueError(f"robot `{robot.name}` cannot travel (speed 0)")
                else:
                    t = int(math.ceil(d / robot.speed / self.tick - 1e-9))
            self._travel[key] = t
        return t

    def distance(self, a: int, b: int) -> float:
        key = (a, b)
        d = self._distance.get(key)
        if d is None:
            if len(self._distance) > 500_000:
                self._distance.clear()
            la, lb = self.locations[a], self.locations[b]
            if la is None or lb is None:
                d = 0.0
            elif (la.point is None or lb.point is None or not self.model.distances) and len(la.coords) == len(lb.coords):
                if self.model.metric == "manhattan":
                    d = float(sum(abs(x - y) for x, y in zip(la.coords, lb.coords, strict=True)))
                else:
                    d = math.dist(la.coords, lb.coords)
            else:
                d = self.model.distance(la, lb)
            self._distance[key] = d
        return d

    # ------------------------------------------------------------------ options
    def options_for(self, job: ir.Job | ir.Template, carriers: list[tuple[str, set[str]]] = (), carry=None) -> list[Option]:
        """Every plan x distinct eligible robots (not down), in plan order then robot order,
        robots that may not carry on a continuity arc excluded."""
        down = {self.robots[i].name for i in range(self.n_robots) if self.down0[i]}
        options = []
        for p, plan in enumerate(job.plans):
            per_op = []
            for op in plan.operations:
                names = [n for n in eligible_robots(self.model, job, op) if n not in down]
                for operation, allowed in carriers:
                    if operation == op.operation:
                        names = [n for n in names if n in allowed]
                per_op.append([self.robot_index[n] for n in names])
            ops = tuple(op.operation for op in plan.operations)
            for combo in itertools.product(*per_op):
                if len(set(combo)) != len(combo):
                    continue
                duration = max((self.fixed[(r, o)] + (carry[r] if carry else 0) for r, o in zip(combo, ops, strict=True)),
                               default=0)
                options.append(Option(p, combo, ops, sum(1 << r for r in combo), duration))
                if len(options) >= MAX_ENUMERATED:
                    return options
        return options

    def job_specs(self, model: ir.Model, types: dict[str, int]) -> list[JobSpec]:
        """The pending jobs of ``model`` (not done in its state), in its order, with their options."""
        done = set(model.state.jobs_done)
        jobs = [j for j in model.jobs if j.name not in done]
        index = {j.name: i for i, j in enumerate(jobs)}
        graph = precedence_graph(model)
        continuity: dict[str, list[ir.Continuity]] = {}
        for c in model.continuity:
            continuity.setdefault(c.source, []).append(c)
        by_name = {j.name: j for j in model.jobs}
        specs = []
        for i, job in enumerate(jobs):
            carriers = []
            for c in continuity.get(job.name, []):
                target = by_name[c.target]
                carriers.append((c.operation, {r for p in target.plans for o in p.operations if o.operation == c.operation
                                               for r in eligible_robots(model, target, o)}))
            carry = None
            start, end = self.location_id(job.start), self.location_id(job.end)
            if job.kind == "move":
                carry = tuple(self.travel(r, start, end) for r in range(self.n_robots))
            key = _signature(job) if not carriers and carry is None else None
            options = self._option_cache.get(key) if key is not None else None
            if options is None:
                options = self.options_for(job, carriers, carry)
                if key is not None:
                    self._option_cache[key] = options
            spec = JobSpec(i, job.name, types.get(job_type(job)), start, end, self.timing.ticks(job.release),
                           job.plans, options, carry=carry or ())
            spec.preds = [index[p] for p in graph.predecessors(job.name) if p in index]
            spec.succs = [index[s] for s in graph.successors(job.name) if s in index]
            spec.continuity = [(index[c.target], c.operation) for c in continuity.get(job.name, []) if c.target in index]
            specs.append(spec)
        return specs

    # ------------------------------------------------------------------ episode
    def load(self, jobs: list[JobSpec], visible: int, rng: np.random.Generator, names: list[str] | None = None) -> None:
        """Start a project: ``jobs`` in arrival order, a visible window of ``visible``."""
        for spec in jobs:
            if not spec.options:
                raise SpdlError([Diagnostic("E604", f"job `{spec.name}` cannot be staffed with the robots available",
                                            help="bring a robot back, relax its restrictions or add a plan")])
        self.jobs = jobs
        self.n = len(jobs)
        self.visible_size = visible
        self.rng = rng
        self.now = 0
        n = self.n
        self.waiting_preds = [len(j.preds) for j in jobs]
        self.t0: list[int | None] = [None] * n
        self.assigned: list[Assignment | None] = [None] * n
        self.done = [False] * n
        self.n_done = 0
        self.n_assigned = 0
        self.ready = [j.index for j in jobs if not j.preds]
        self.free_at = list(self.busy0)
        self.proj_free = list(self.busy0)
        self.loc = list(self.loc0)
        self.cur_job = [-1] * self.n_robots
        self.down = list(self.down0)
        self.reserved: list[tuple[int, str] | None] = [None] * self.n_robots
        self.reservations = [0] * n  # robots reserved for job i
        self.energy = [0.0] * self.n_robots
        self.running: list[tuple[int, int]] = []  # heap-free: sorted (end, job)
        self.log: list[Assignment] = []
        self._update_visible()

    @property
    def finished(self) -> bool:
        return self.n_done == self.n

    def _update_visible(self) -> None:
        self.visible = self.ready[: self.visible_size]
        now = self.now
        t0 = self.t0
        for j in self.visible:
            if t0[j] is None:
                t0[j] = now

    def idle_bits(self) -> int:
        """Robots free now, not down and not reserved by continuity."""
        bits = 0
        now = self.now
        for r in range(self.n_robots):
            if self.free_at[r] <= now and not self.down[r] and self.reserved[r] is None:
                bits |= 1 << r
        return bits

    def allowed(self, j: int, opt: Option) -> bool:
        """Continuity reservations and energy, idleness aside."""
        if self.reservations[j]:
            if opt.bits & self.reservations[j] != self.reservations[j]:
                return False
            for r, op in zip(opt.robots, opt.ops, strict=True):
                res = self.reserved[r]
                if res is not None and res != (j, op):
                    return False
                if res is None and any(self.reserved[q] == (j, op) for q in range(self.n_robots)):
                    return False  # another robot is reserved for this operation here
        else:
            for r in opt.robots:
                if self.reserved[r] is not None:
                    return False
        return not self.uses_energy or self._energy_ok(j, opt)

    def startable(self, j: int, opt: Option, idle: int | None = None) -> bool:
        """Can ``opt`` be assigned to job ``j`` now?"""
        if idle is None:
            idle = self.idle_bits()
        if self.reservations[j]:
            now = self.now
            for r in opt.robots:
                if self.free_at[r] > now or self.down[r]:
                    return False
            return self.allowed(j, opt)
        if opt.bits & ~idle:
            return False
        return not self.uses_energy or self._energy_ok(j, opt)

    def _energy_need(self, j: int, r: int, op: str) -> float:
        robot = self.robots[r]
        ability = robot.ability(op)
        need = ability.energy if ability else 0.0
        if robot.travel_energy:
            need += robot.travel_energy * max(0.0, self.distance(self.loc[r], self.jobs[j].start) - robot.reach)
        return need

    def _energy_ok(self, j: int, opt: Option) -> bool:
        for r, op in zip(opt.robots, opt.ops, strict=True):
            cap = self.capacity[r]
            if cap is not None and self.energy[r] + self._energy_need(j, r, op) > cap + 1e-9:
                return False
        return True

    def projected_start(self, j: int, opt: Option, free: list[int] | None = None, loc: list[int] | None = None) -> int:
        """When ``opt`` would start if assigned as soon as its robots are free (``free``; default: now)."""
        spec = self.jobs[j]
        now = self.now
        start = max(now, spec.release)
        loc = loc or self.loc
        for r in opt.robots:
            at = (max(free[r], now) if free is not None else now) + self.travel(r, loc[r], spec.start)
            if at > start:
                start = at
        return start

    def worst(self, j: int) -> int:
        """``t_jw``: the longest projected completion (ticks from now) over every capable assignment."""
        return max(self.projected_start(j, o) + o.duration for o in self.jobs[j].options) - self.now

    # ------------------------------------------------------------------ actions
    def assign(self, j: int, opt: Option, out: list[Completion] | None = None) -> Assignment:
        """Start ``opt`` on job ``j`` (the caller checked :meth:`startable`); a job of no duration
        completes at once (appended to ``out``)."""
        spec = self.jobs[j]
        now = self.now
        start = self.projected_start(j, opt)
        worst = self.worst(j)
        duration = 0
        for r, op in zip(opt.robots, opt.ops, strict=True):
            ability = self.samplers.get((r, op))
            ticks = self.fixed[(r, op)] if ability is None else self._sample(ability)
            if spec.carry:
                ticks += spec.carry[r]
            if ticks > duration:
                duration = ticks
        end = start + duration
        projected_end = start + opt.duration
        a = Assignment(j, opt, now, start, end, projected_end, worst, projected_end - now)
        for r, op in zip(opt.robots, opt.ops, strict=True):
            if self.uses_energy:
                self.energy[r] += self._energy_need(j, r, op)
            self.free_at[r] = end
            self.proj_free[r] = projected_end
            self.cur_job[r] = j
            if spec.end != self.loc_none:
                self.loc[r] = spec.end
            elif spec.start != self.loc_none:
                self.loc[r] = spec.start
            if self.reserved[r] is not None and self.reserved[r][0] == j:
                self.reserved[r] = None
        self.reservations[j] = 0
        for target, operation in spec.continuity:
            for r, op in zip(opt.robots, opt.ops, strict=True):
                if op == operation:
                    self.reserved[r] = (target, operation)
                    self.reservations[target] |= 1 << r
        self.assigned[j] = a
        self.n_assigned += 1
        self.log.append(a)
        self.ready.remove(j)
        bisect.insort(self.running, (end, j))
        self._update_visible()
        if end <= now:
            self._complete_due(out)
        return a

    def _sample(self, ability: ir.Ability) -> int:
        rng = self.rng
        total = 0.0
        minor = ability.minor
        for _ in range(MAX_ATTEMPTS):
            t = ability.duration.sample(rng)
            if minor is not None and minor.probability and rng.random() < minor.probability:
                t += minor.delay.sample(rng)
            total += max(0.0, t)
            if not ability.major or rng.random() >= ability.major:
                break
        ticks = round(total / self.tick)
        if total > 0:
            ticks = max(1, ticks)
        return int(ticks)

    def next_event(self) -> int | None:
        """The next tick at which a robot becomes free (a job ends, a busy robot is released)."""
        now = self.now
        best = None
        for r in range(self.n_robots):
            t = self.free_at[r]
            if t > now and not self.down[r] and (best is None or t < best):
                best = t
        return best

    def _complete_due(self, out: list[Completion] | None = None) -> None:
        now = self.now
        changed = False
        while self.running and self.running[0][0] <= now:
            end, j = self.running.pop(0)
            self.done[j] = True
            self.n_done += 1
            if out is not None:
                out.append(Completion(j, end, self.t0[j]))
            for r in self.assigned[j].option.robots:
                if self.cur_job[r] == j:
                    self.cur_job[r] = -1
            for s in self.jobs[j].succs:
                self.waiting_preds[s] -= 1
                if self.waiting_preds[s] == 0:
                    bisect.insort(self.ready, s)
            changed = True
        if changed:
            self._update_visible()

    def advance_to(self, target: int, out: Advance | None = None) -> Advance:
        """Move the clock to ``target``, completing jobs on the way; the queue term of the
        expanded reward is charged for every tick left behind (``t`` from ``now`` to ``target - 1``)."""
        out = out or Advance()
        while self.now < target:
            stop = target
            if self.running and self.running[0][0] < stop:
                stop = self.running[0][0]
            k = stop - self.now
            if self.visible:
                # sum_{t=now}^{stop-1} sum_i (t - t0_i)
                base = sum(self.now - self.t0[j] for j in self.visible)
                out.queue_charge += k * base + len(self.visible) * k * (k - 1) // 2
            out.ticks += k
            self.now = stop
            self._complete_due(out.completed)
        return out

    # ------------------------------------------------------------------ results
    def makespan(self) -> int:
        return max((a.end for a in self.log), default=0)

    def schedule(self, method: str | None = None) -> Schedule:
        """The trajectory so far (every assigned job, with its actual start and end) as a :class:`Schedule`."""
        tick = self.tick
        entries = []
        for a in sorted(self.log, key=lambda a: (a.start, a.job)):
            spec = self.jobs[a.job]
            plan = spec.plans[a.option.plan]
            keys = operation_keys([op.operation for op in plan.operations])
            entries.append(ScheduledJob(job=spec.name, plan=plan.name, start=a.start * tick, end=a.end * tick,
                                        robots={k: self.robots[r].name for k, r in zip(keys, a.option.robots, strict=True)}))
        makespan = max((e.end for e in entries), default=0.0)
        return Schedule(status="simulated" if self.finished else "partial", objective=makespan, makespan=makespan,
                        tick=tick, jobs=entries, method=method,
                        duration="mean" if self.sampled else self.timing.statistic)


def job_type(job: ir.Job | ir.Template) -> str:
    """The type a job is observed as: its ``type``, else its kind (``move``, ``affix``, ``task``)."""
    if job.type:
        return job.type
    return getattr(job, "kind", None) or job.name


def _signature(job: ir.Job | ir.Template):
    return (tuple((p.name, tuple((o.operation, tuple(o.robots) if o.robots is not None else None) for o in p.operations))
                  for p in job.plans), tuple(job.robots) if job.robots is not None else None)


def ceil_div(a: float, b: float) -> int:
    return int(math.ceil(a / b - 1e-9))
