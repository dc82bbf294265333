"""bench/best_known.py's routing model: the same optimum as spdl's own CP-SAT model, on a project small enough
for both to prove it (two formulations of the paper's problem that must agree)."""

from __future__ import annotations

import sys
from pathlib import Path

from ortools.sat.python import cp_model

from spdl.cpsat import Options, solve
from spdl.scheduling.routes import Routes
from spdl.scheduling.verify import verify
from spdl.semantics.instance import Instance

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from best_known import routing_model, sequences  # noqa: E402
from peers import _schedule_of, project  # noqa: E402


def test_the_routing_model_proves_spdls_optimum_and_its_routes_verify():
    model = project(3, jobs=8)
    routes = Routes(Instance(model))
    assert routes.additive
    cp, literals = routing_model(routes, [[] for _ in range(routes.nr)])
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 2
    solver.parameters.max_time_in_seconds = 60
    assert solver.solve(cp) == cp_model.OPTIMAL
    seqs = sequences(solver, literals, routes.nr)
    assert sorted(j for seq in seqs for j in seq) == list(range(routes.n))
    schedule = _schedule_of(routes.inst, seqs)
    assert not verify(model, schedule) and schedule.makespan == solver.objective_value
    own = solve(model, Options(time_limit=60, workers=2))
    assert own.status == "optimal" and own.makespan == solver.objective_value
