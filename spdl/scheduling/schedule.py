"""A schedule: which plan each job runs, on which robots, from when to when.

The JSON form (docs/backends/cpsat.md) is what ``spdl solve -o`` writes and
``spdl verify`` reads. Times are in the model's time unit. ``robots`` maps each
operation of the plan to its robot; an operation that occurs twice in a plan is
keyed ``hold``, ``hold#2``, ...
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field


class ScheduledJob(BaseModel):
    model_config = ConfigDict(extra="forbid")

    job: str
    plan: str
    start: float
    end: float
    robots: dict[str, str]


class Schedule(BaseModel):
    model_config = ConfigDict(extra="forbid")

    #: ``optimal``, ``feasible``, ``infeasible``, ``unknown`` or ``heuristic`` (a dispatcher's)
    status: str
    objective: float | None = None
    makespan: float | None = None
    lower_bound: float | None = None
    #: the time step the schedule was computed in (model time units)
    tick: float = 1.0
    jobs: list[ScheduledJob] = Field(default_factory=list)
    #: ``cpsat``, ``greedy``, ``ect``, ``random`` or a user's name
    method: str | None = None
    #: the duration statistic used: ``mean`` or ``pNN``
    duration: str = "mean"
    #: the time the schedule starts from (a snapshot's time when replanning)
    time: float = 0.0

    @property
    def gap(self) -> float | None:
        if self.objective is None or self.lower_bound is None or self.objective == 0:
            return None
        return max(0.0, (self.objective - self.lower_bound) / abs(self.objective))

    def by_job(self) -> dict[str, ScheduledJob]:
        return {j.job: j for j in self.jobs}

    @classmethod
    def read(cls, path: str | Path) -> Schedule:
        return cls.model_validate_json(Path(path).read_text(encoding="utf-8"))


def operation_keys(operations: list[str]) -> list[str]:
    """``[hold, weld, hold]`` → ``[hold, weld, hold#2]``: the keys of ``ScheduledJob.robots``."""
    seen: dict[str, int] = {}
    keys = []
    for op in operations:
        seen[op] = seen.get(op, 0) + 1
        keys.append(op if seen[op] == 1 else f"{op}#{seen[op]}")
    return keys
