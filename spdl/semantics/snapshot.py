"""State snapshots: where an assembly stands now, for replanning.

A snapshot (JSON, documented in docs/backends/cpsat.md) says which jobs are
done, which are in progress (their robots are busy until a time), where robots
are, which robots are down and which components broke. :func:`apply_snapshot`
turns a model and a snapshot into the remaining problem: the same kind of
model, so every backend replans with no special case.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx
from pydantic import BaseModel, ConfigDict, Field

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.structure import precedence_graph


class InProgress(BaseModel):
    model_config = ConfigDict(extra="forbid")

    job: str
    #: the robots working on it; they are busy until ``until`` and end at the job's end location
    robots: list[str] = Field(default_factory=list)
    until: float


class RobotSnapshot(BaseModel):
    model_config = ConfigDict(extra="forbid")

    #: a point name or coordinates
    at: str | list[float] | None = None
    down: bool = False
    energy: float | None = None


class Snapshot(BaseModel):
    model_config = ConfigDict(extra="forbid")

    #: now, in model time units: nothing new starts earlier
    time: float = 0.0
    done: list[str] = Field(default_factory=list)
    in_progress: list[InProgress] = Field(default_factory=list)
    robots: dict[str, RobotSnapshot] = Field(default_factory=dict)
    #: components found broken: their move jobs, and every job after those, are redone
    broken: list[str] = Field(default_factory=list)

    @classmethod
    def read(cls, path: str | Path) -> Snapshot:
        text = Path(path).read_text(encoding="utf-8")
        return cls.model_validate_json(text)


def _fail(message: str, help: str | None = None) -> SpdlError:
    return SpdlError([Diagnostic("E701", message, help=help)])


def apply_snapshot(model: ir.Model, snapshot: Snapshot) -> ir.Model:
    """The remaining problem after ``snapshot``; raises :class:`SpdlError` on a snapshot that does not fit."""
    jobs = {j.name: j for j in model.jobs}
    robots = {r.name: r for r in model.robots}
    points = {p.name: p for p in model.points}
    for name in snapshot.done + [p.job for p in snapshot.in_progress]:
        if name not in jobs:
            raise _fail(f"snapshot names unknown job `{name}`")
    for name in list(snapshot.robots) + [r for p in snapshot.in_progress for r in p.robots]:
        if name not in robots:
            raise _fail(f"snapshot names unknown robot `{name}`")
    components = {c.name for c in model.components}
    for name in snapshot.broken:
        if name not in components:
            raise _fail(f"snapshot names unknown component `{name}`")

    graph = precedence_graph(model)
    done = set(model.state.jobs_done) | set(snapshot.done)
    redo: set[str] = set()
    for component in snapshot.broken:
        for job in model.jobs:
            if job.kind == "move" and job.component == component:
                redo.add(job.name)
                redo |= nx.descendants(graph, job.name)
    done -= redo
    in_progress = {p.job: p for p in snapshot.in_progress if p.job not in redo}

    new = model.model_copy(deep=True)
    new._source_map = model.source_map
    state = new.state
    state.jobs_done = sorted(done | set(in_progress))
    for component in snapshot.broken:
        cs = state.components.setdefault(component, ir.ComponentState())
        cs.broken, cs.in_position = True, False
    for name, rs in snapshot.robots.items():
        target = state.robots.setdefault(name, ir.RobotState())
        if rs.down:
            target.available = False
        if rs.energy is not None:
            target.energy = rs.energy
        if rs.at is not None:
            if isinstance(rs.at, str):
                if rs.at not in points:
                    raise _fail(f"snapshot puts robot `{name}` at unknown point `{rs.at}`")
                target.location = ir.Location(point=rs.at, coords=points[rs.at].location)
            else:
                target.location = ir.Location(coords=tuple(rs.at))
    for robot in new.robots:
        rs = state.robots.setdefault(robot.name, ir.RobotState())
        rs.busy_until = max(rs.busy_until, snapshot.time)
    for progress in in_progress.values():
        job = jobs[progress.job]
        for name in progress.robots:
            rs = state.robots.setdefault(name, ir.RobotState())
            rs.busy_until = max(rs.busy_until, progress.until)
            if job.end is not None:
                rs.location = job.end
    # successors of a job in progress cannot start before it ends
    ends = {p.job: p.until for p in in_progress.values()}
    for job in new.jobs:
        job.release = max(job.release, snapshot.time)
        for pred in graph.predecessors(job.name):
            if pred in ends:
                job.release = max(job.release, ends[pred])
    return new


def pending_jobs(model: ir.Model) -> list[ir.Job]:
    """Jobs still to do: those not done in the model's state."""
    done = set(model.state.jobs_done)
    return [j for j in model.jobs if j.name not in done]
