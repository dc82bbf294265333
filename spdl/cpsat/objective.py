"""The criteria a solve minimises (lexicographically): their CP-SAT expressions, and their values computed from
a schedule itself (what the solve reports, whatever found the schedule)."""

from __future__ import annotations

from spdl import ir
from spdl.cpsat.variables import Compiled
from spdl.scheduling.schedule import Schedule
from spdl.semantics.instance import Instance

WEIGHT_SCALE = 1000


def objectives(c: Compiled, travel_terms: list) -> dict:
    """Each criterion's expression in ticks (weights scaled by :data:`WEIGHT_SCALE`; travel: the circuits' arcs)."""
    return {
        "makespan": c.makespan,
        "weighted_completion": sum(int(round(j.weight * WEIGHT_SCALE)) * c.end[j.name] for j in c.jobs),
        "travel": sum(travel_terms),
    }


def scale(criterion: str, tick: float) -> float:
    """Model time units per unit of the criterion's expression."""
    return tick / WEIGHT_SCALE if criterion == "weighted_completion" else tick


def objective_value(model: ir.Model, schedule: Schedule, criterion: str, instance: Instance) -> float:
    """The value of ``criterion`` for ``schedule``, computed from the schedule itself (model time units)."""
    if criterion == "makespan":
        return max((e.end for e in schedule.jobs), default=0.0)
    if criterion == "weighted_completion":
        weights = {j.name: j.weight for j in model.jobs}
        return sum(weights[e.job] * e.end for e in schedule.jobs)
    # travel: each robot's jobs in start order, from its start location
    specs = {s.name: s for s in instance.jobs}
    total = 0
    for robot, entries in schedule.robot_jobs().items():
        start = instance.robots[instance.robot_index[robot]]
        where = start.location
        for e in entries:
            spec = specs[e.job]
            total += instance.travel(start.index, where, spec.start)
            if spec.end != instance.locations.none:
                where = spec.end
    return total * instance.tick


def stage_value(c: Compiled, schedule: Schedule, criterion: str, instance: Instance) -> int:
    """``criterion`` of ``schedule`` in the solver's integer units (what ``c.objectives[criterion]`` equals)."""
    timing = c.timing
    if criterion == "makespan":
        return max((timing.ticks(e.end) for e in schedule.jobs), default=0)
    if criterion == "weighted_completion":
        weights = {j.name: j.weight for j in c.jobs}
        return sum(int(round(weights[e.job] * WEIGHT_SCALE)) * timing.ticks(e.end) for e in schedule.jobs)
    return int(round(objective_value(c.model, schedule, "travel", instance) / instance.tick))
