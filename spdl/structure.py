"""Structural queries on the IR that every stage asks: the precedence graph, who may do an
operation, whether a plan can be staffed. Part of the contract (like :mod:`spdl.ir`), so the
language's checks and the semantic core read the same answers."""

from __future__ import annotations

import networkx as nx

from spdl import ir


def precedence_graph(model: ir.Model) -> nx.DiGraph:
    graph = nx.DiGraph()
    graph.add_nodes_from(j.name for j in model.jobs)
    graph.add_edges_from((a.source, a.target) for a in model.precedence)
    return graph


def eligible_robots(model: ir.Model, job: ir.Job | ir.Template, op: ir.PlanOperation,
                    robots: list[ir.Robot] | None = None) -> list[str]:
    """Robots that may do ``op`` in ``job``: they have the ability and pass every restriction."""
    robots = model.robots if robots is None else robots
    allowed_job = set(job.robots) if job.robots is not None else None
    allowed_op = set(op.robots) if op.robots is not None else None
    return [
        r.name
        for r in robots
        if r.ability(op.operation) is not None
        and (allowed_job is None or r.name in allowed_job)
        and (allowed_op is None or r.name in allowed_op)
    ]


def plan_staffable(model: ir.Model, job: ir.Job | ir.Template, plan: ir.Plan, cache: dict[tuple[tuple[str, ...], ...], bool] | None = None,
                   robots: list[ir.Robot] | None = None) -> bool:
    """Can distinct robots (of ``robots``, default all) cover every operation of ``plan``? (bipartite matching)"""
    candidates = [tuple(eligible_robots(model, job, op, robots)) for op in plan.operations]
    key = tuple(candidates)
    if cache is not None and key in cache:
        return cache[key]
    ok = _matching_size(candidates) == len(candidates)
    if cache is not None:
        cache[key] = ok
    return ok


def _matching_size(candidates: list[tuple[str, ...]]) -> int:
    if any(not c for c in candidates):
        return -1
    graph = nx.Graph()
    ops = [("op", i) for i in range(len(candidates))]
    graph.add_nodes_from(ops)
    for i, robots in enumerate(candidates):
        graph.add_edges_from((("op", i), ("robot", r)) for r in robots)
    matching = nx.bipartite.hopcroft_karp_matching(graph, top_nodes=ops)
    return int(sum(1 for node in matching if node[0] == "op"))
