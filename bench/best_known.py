"""How far the paper's projects are from their best known schedules: where the 0.95x routing goal stands.

For each project (seeds of ``bench/peers.py``'s ``project``), the routes search runs from the
ECT warm start with several search seeds for many steps (no clock: reproducible), and once
more from OR-Tools routing's own schedule; then CP-SAT gets a pure routing model of the
project — one circuit per robot over the jobs, a route's length its robot's free time plus
its durations and travels (exact here: no job waits, :attr:`Routes.additive`), the makespan
the longest route — hinted with the best schedule, for ``--cpsat-seconds`` on
``--cpsat-workers`` workers. It prints, per project, what each found and CP-SAT's bound, and
the means: the best known mean is what spdl's 10 s mean could at best reach.

    python bench/best_known.py [--projects 10] [--search-seeds 4] [--steps 60000] [--cpsat-seconds 60] [--cpsat-workers 4]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from ortools.sat.python import cp_model

sys.path.insert(0, str(Path(__file__).resolve().parent))

from peers import _schedule_of, project, routing  # noqa: E402

from spdl.scheduling.dispatch import dispatch  # noqa: E402
from spdl.scheduling.routes import Routes, Search  # noqa: E402
from spdl.scheduling.verify import verify  # noqa: E402
from spdl.semantics.instance import Instance  # noqa: E402

Arcs = dict[tuple[int, int, int], cp_model.IntVar]


def routing_model(routes: Routes, hint: list[list[int]]) -> tuple[cp_model.CpModel, Arcs]:
    """Min-max open routes: node 0 is a robot's start (and free end), node j+1 job j; ``hint``: robots' sequences.
    The arc literals, by ``(robot, from node, to node)``, come back with the model."""
    assert routes.additive and routes.tables is not None
    cp = cp_model.CpModel()
    makespan = cp.new_int_var(0, 10**7, "makespan")
    serves: dict[tuple[int, int], cp_model.IntVar] = {}
    literals: Arcs = {}
    for r in range(routes.nr):
        table, after = routes.tables[r], routes.after
        duration = {j: o.duration for j in range(routes.n) for o in routes.options[j] if o.robots == (r,)}
        path = [0] + [j + 1 for j in hint[r]] + [0]
        used = set(zip(path, path[1:], strict=False)) if hint[r] else {(0, 0)}
        # (from, to, length added): the start's self-loop (an idle robot), out of the start, back (free), between jobs
        edges = [(0, 0, 0)]
        for j, d in duration.items():
            edges += [(0, j + 1, table[routes.loc0[r]][after[j]] + d), (j + 1, 0, 0)]
            edges += [(j + 1, k + 1, table[after[j]][after[k]] + dk) for k, dk in duration.items() if k != j]
        arcs, length = [], []
        for a, b, cost in edges:
            lit = literals[r, a, b] = cp.new_bool_var(f"r{r}:{a}>{b}")
            arcs.append((a, b, lit))
            cp.add_hint(lit, (a, b) in used)
            if cost:
                length.append(cost * lit)
        for j in duration:  # a job the robot does not do: its node's self-loop
            serves[j, r] = lit = cp.new_bool_var(f"r{r}:{j}")
            cp.add_hint(lit, j in hint[r])
            arcs.append((j + 1, j + 1, ~lit))
        cp.add_circuit(arcs)
        cp.add(makespan >= routes.free0[r] + sum(length))
    for j in range(routes.n):
        cp.add_exactly_one([lit for (k, _), lit in serves.items() if k == j])
    cp.minimize(makespan)
    return cp, literals


def sequences(solver: cp_model.CpSolver, literals: Arcs, robots: int) -> list[list[int]]:
    """Each robot's jobs in visiting order, read off its circuit from node 0."""
    nxt = {(r, a): b for (r, a, b), lit in literals.items() if a != b and solver.boolean_value(lit)}
    out = []
    for r in range(robots):
        seq, node = [], nxt.get((r, 0), 0)
        while node != 0:
            seq.append(node - 1)
            node = nxt[r, node]
        out.append(seq)
    return out


def best_known(seed: int, search_seeds: int, steps: int, cpsat_seconds: float, workers: int,
               routing_seconds: float) -> dict:
    model = project(seed)
    instance = Instance(model)
    routes = Routes(instance)
    warm = dispatch(model, "ect", commit="early", instance=instance)
    found: list[tuple[float, list[list[int]]]] = []
    row: dict = {"project": seed}
    values = []
    for s in range(search_seeds):
        choice, seqs = routes.from_schedule(warm)
        choice, seqs, cost = Search(routes, choice, seqs, s).run(1e9, steps=steps)
        values.append(cost[1])
        found.append((cost[1], seqs))
    row["search"] = values
    peer = _schedule_of(instance, routing(instance, routing_seconds))
    choice, seqs = routes.from_schedule(peer)
    choice, seqs, cost = Search(routes, choice, seqs, search_seeds).run(1e9, steps=steps)
    row["routing"], row["search_from_routing"] = peer.makespan, cost[1]
    found.append((cost[1], seqs))
    best, hint = min(found, key=lambda x: x[0])
    cp, literals = routing_model(routes, hint)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = cpsat_seconds
    solver.parameters.num_workers = workers
    started = time.perf_counter()
    code = solver.solve(cp)
    row["cpsat"] = None
    if code in (cp_model.OPTIMAL, cp_model.FEASIBLE):  # its schedule, decoded with spdl's rules and checked
        schedule = _schedule_of(instance, sequences(solver, literals, routes.nr))
        assert not verify(model, schedule) and schedule.makespan == solver.objective_value
        row["cpsat"] = schedule.makespan
    row["bound"] = solver.best_objective_bound
    row["cpsat_status"] = solver.status_name(code)
    row["cpsat_seconds"] = round(time.perf_counter() - started, 1)
    row["best"] = min(v for v in (best, row["cpsat"]) if v is not None)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--projects", type=int, default=10)
    parser.add_argument("--search-seeds", type=int, default=4)
    parser.add_argument("--steps", type=int, default=60_000)
    parser.add_argument("--routing-seconds", type=float, default=10)
    parser.add_argument("--cpsat-seconds", type=float, default=60)
    parser.add_argument("--cpsat-workers", type=int, default=4)
    parser.add_argument("--out", help="write the rows as JSON here")
    args = parser.parse_args(argv)
    rows = []
    for seed in range(args.projects):
        row = best_known(seed, args.search_seeds, args.steps, args.cpsat_seconds, args.cpsat_workers,
                         args.routing_seconds)
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(f"\n{args.projects} projects; routes search {args.search_seeds} seeds x {args.steps} steps from ECT and "
          f"1 from routing's {args.routing_seconds:g} s schedule; CP-SAT routing model {args.cpsat_seconds:g} s on "
          f"{args.cpsat_workers} workers from the best")
    for i in range(args.search_seeds):
        print(f"search seed {i}: mean {statistics.mean(r['search'][i] for r in rows):.2f}")
    print(f"best of the search seeds: mean {statistics.mean(min(r['search']) for r in rows):.2f}")
    print(f"search from routing's schedule: mean {statistics.mean(r['search_from_routing'] for r in rows):.2f}")
    print(f"best known: mean {statistics.mean(r['best'] for r in rows):.2f}")
    print(f"CP-SAT bound: mean {statistics.mean(r['bound'] for r in rows):.2f}")
    improved = sum(1 for r in rows if r["cpsat"] is not None and r["cpsat"] < min(min(r["search"]), r["search_from_routing"]))
    print(f"CP-SAT improved on the search in {improved} of {len(rows)} projects")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
