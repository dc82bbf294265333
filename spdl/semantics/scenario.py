"""Sampling concrete projects from a model's ``scenario`` (a job stream).

A sampled project is an ordinary model: the scenario's templates instantiated
as jobs ``job[0]``, ``job[1]``, ... at locations drawn from its region, in the
order they arrive. Every backend can take it (CP-SAT solves it offline with
full knowledge; the Gym environment reveals it a visible window at a time).
"""

from __future__ import annotations

import numpy as np

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError


def get_scenario(model: ir.Model, name: str | None = None) -> ir.Scenario:
    if not model.scenarios:
        raise SpdlError([Diagnostic("E701", "the model declares no scenario", help="add a `scenario` declaration")])
    if name is None:
        return model.scenarios[0]
    for scenario in model.scenarios:
        if scenario.name == name:
            return scenario
    known = ", ".join(s.name for s in model.scenarios)
    raise SpdlError([Diagnostic("E701", f"unknown scenario `{name}`", help=f"scenarios: {known}")])


def sample_locations(region: ir.Region, count: int, rng: np.random.Generator) -> list[tuple[float, ...]]:
    if isinstance(region, ir.Grid):
        xs = rng.integers(0, region.width, size=count)
        ys = rng.integers(0, region.height, size=count)
        return [(float(x) * region.cell, float(y) * region.cell) for x, y in zip(xs, ys, strict=True)]
    low, high = np.asarray(region.low), np.asarray(region.high)
    return [tuple(float(v) for v in low + rng.random(len(low)) * (high - low)) for _ in range(count)]


def sample_project(model: ir.Model, scenario: str | ir.Scenario | None = None, seed: int | None = None) -> ir.Model:
    """One project of ``scenario`` (default: the model's first), seeded by ``seed`` or the scenario's seed."""
    sc = scenario if isinstance(scenario, ir.Scenario) else get_scenario(model, scenario)
    rng = np.random.default_rng(seed if seed is not None else sc.seed)
    templates = {t.name: t for t in model.templates}
    names = list(sc.mix)
    weights = np.asarray([sc.mix[n] for n in names], dtype=float)
    kinds = rng.choice(len(names), size=sc.jobs, p=weights / weights.sum())
    locations = sample_locations(sc.region, sc.jobs, rng)
    jobs = []
    for i, (kind, where) in enumerate(zip(kinds, locations, strict=True)):
        template = templates[names[int(kind)]]
        location = ir.Location(coords=where)
        jobs.append(
            ir.Job(name=f"job[{i}]", kind="task", start=location, end=location,
                   plans=[p.model_copy(deep=True) for p in template.plans], robots=template.robots,
                   type=template.type or template.name, weight=template.weight)
        )
    project = model.model_copy(deep=True)
    project.jobs = jobs
    project.precedence, project.continuity = [], []
    if not sc.travel:
        for robot in project.robots:
            robot.speed = None
    return project
