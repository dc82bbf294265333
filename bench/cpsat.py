"""CP-SAT benchmark: the paper's setup, job-shop classics, compile times.

1. The paper's experiment: 20 seeded random 50-job projects of
   examples/paper_rl.spd (20 x 20 grid, Table 2 times, three robots, travel at
   1 cell/step). Mean makespan of the dispatchers as the paper runs them (they
   see the 3-job visible queue, robots committed when idle — the same rules and
   numbers as ``spdl simulate --durations mean``), of ECT with full knowledge
   (idle commitment, and committed early: the list scheduler CP-SAT's warm start
   uses), and of CP-SAT (offline, full knowledge, 10 s,
   2 workers), with CP-SAT's mean gap to its own lower bound.
2. ft06 (optimum 55) and la01 (optimum 666) imported from the standard files.
3. Time to compile examples/truss.spd and a 500-job model to a CpModel.

    python bench/cpsat.py [--projects 20] [--time-limit 10] [--workers 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import spdl
from spdl.cpsat import Options, compile_model, solve
from spdl.lang.importers import import_file
from spdl.scheduling.dispatch import dispatch
from spdl.scheduling.verify import verify
from spdl.semantics.scenario import get_scenario, sample_project

ROOT = Path(__file__).resolve().parents[1]


def paper(projects: int, time_limit: float, workers: int) -> bool:
    model = spdl.load(ROOT / "examples" / "paper_rl.spd")
    window = get_scenario(model).visible
    rows: dict[str, list[float]] = {"random": [], "greedy": [], "ect": [], "ect (full knowledge)": [],
                                    "ect (full, committed early)": [], "cpsat": []}
    gaps, elapsed = [], []
    for seed in range(projects):
        project = sample_project(model, seed=seed)
        for method in ("random", "greedy", "ect"):
            rows[method].append(dispatch(project, method, seed=seed, window=window).makespan)
        rows["ect (full knowledge)"].append(dispatch(project, "ect").makespan)
        rows["ect (full, committed early)"].append(dispatch(project, "ect", commit="early").makespan)
        started = time.perf_counter()
        schedule = solve(project, Options(time_limit=time_limit, workers=workers, seed=seed))
        elapsed.append(time.perf_counter() - started)
        if verify(project, schedule):
            print(f"project {seed}: CP-SAT schedule fails the checker", file=sys.stderr)
            return False
        rows["cpsat"].append(schedule.makespan)
        gaps.append(schedule.gap or 0.0)
        print(f"  project {seed:2d}: " + "  ".join(f"{k} {v[-1]:g}" for k, v in rows.items()), flush=True)
    print(f"\nThe paper's setup: {projects} projects of 50 jobs; dispatchers see {window} jobs; CP-SAT {time_limit:g} s, {workers} workers")
    print(f"{'method':<22} {'mean makespan':>14} {'std':>7}")
    for name, values in rows.items():
        print(f"{name:<22} {statistics.mean(values):>14.1f} {statistics.pstdev(values):>7.1f}")
    best_dispatcher = min(statistics.mean(rows[m]) for m in ("random", "greedy", "ect"))
    cpsat = statistics.mean(rows["cpsat"])
    improvement = 1 - cpsat / best_dispatcher
    full = 1 - cpsat / statistics.mean(rows["ect (full knowledge)"])
    print(f"CP-SAT vs the best dispatcher: {improvement:.1%} lower (target >= 15%): {'ok' if improvement >= 0.15 else 'MISSED'}")
    print(f"CP-SAT vs ECT with full knowledge: {full:.1%} lower")
    print(f"CP-SAT mean gap to its lower bound: {statistics.mean(gaps):.1%}; mean wall time {statistics.mean(elapsed):.1f} s")
    return improvement >= 0.15


def job_shops(workers: int) -> bool:
    ok = True
    for name, optimum, limit in (("ft06.txt", 55, 60), ("la01.txt", 666, 60)):
        model = spdl.loads(import_file(ROOT / "bench" / "data" / name))
        started = time.perf_counter()
        schedule = solve(model, Options(time_limit=limit, workers=workers))
        took = time.perf_counter() - started
        valid = not verify(model, schedule)
        reached = schedule.makespan == optimum
        ok &= valid and reached
        print(f"{name:<9} makespan {schedule.makespan:g} (optimum {optimum}) status {schedule.status} "
              f"lower bound {schedule.lower_bound:g} in {took:.1f} s{'' if valid else ' INVALID'}")
    return ok


def compile_times() -> None:
    truss = spdl.load(ROOT / "examples" / "truss.spd")
    started = time.perf_counter()
    compiled = compile_model(truss, Options(improve_seconds=0))
    took = time.perf_counter() - started
    print(f"compile truss ({len(truss.jobs)} jobs): {took:.2f} s, {compiled.summary()['variables']:,} variables")
    model = spdl.load(ROOT / "examples" / "paper_rl.spd")
    scenario = get_scenario(model).model_copy(update={"jobs": 500})
    big = sample_project(model, scenario, seed=0)
    started = time.perf_counter()
    compiled = compile_model(big, Options(improve_seconds=0))
    took = time.perf_counter() - started
    print(f"compile 500-job project: {took:.2f} s, {compiled.summary()['variables']:,} variables, "
          f"{compiled.summary()['constraints']:,} constraints")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--projects", type=int, default=20)
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--skip-paper", action="store_true")
    args = parser.parse_args(argv)
    ok = True
    compile_times()
    ok &= job_shops(args.workers)
    if not args.skip_paper:
        ok &= paper(args.projects, args.time_limit, args.workers)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
