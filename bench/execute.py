"""Executor throughput and replanning overhead (docs/uncertainty.md, "Speed").

    python bench/execute.py [--episodes 400] [--replan-episodes 10] [--out bench/data/execute.json]

* episodes per second of ``ect`` and ``replay`` on examples/truss.spd (CPU-bound episodes, no planning
  inside) with 1 worker (in process), 2 local worker processes, and Ray with 2 workers (if installed),
  and the speed-ups over 1 worker; the results are checked to be identical across executors;
* the replanning overhead: ``replan`` episodes, wall seconds per replan (snapshot, warm start, CP-SAT
  within its deterministic budget, left-justification) and per episode against ``replay``; the same
  ``replan`` episodes on 2 local workers (episodes of seconds each, planning inside) and that speed-up.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import spdl
from spdl.execution.execute import ExecuteOptions, execute, initial_plan

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--replan-episodes", type=int, default=10)
    parser.add_argument("--replan-time", type=float, default=0.25)
    parser.add_argument("--threshold", default="20%")
    parser.add_argument("--out", default=str(ROOT / "bench" / "data" / "execute.json"))
    args = parser.parse_args()
    model = spdl.load(ROOT / "examples" / "truss.spd")
    options = ExecuteOptions(plan_time=5.0, replan_time=args.replan_time, threshold=args.threshold)
    plans = {"mean": initial_plan(model, options)[0]}
    rows = []
    reference: dict[str, list] = {}
    executors = [("1 worker", 1, None), ("2 local workers", 2, None)]
    try:
        import ray

        executors.append(("Ray, 2 workers", 2, "local"))
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)  # started before the clock runs
    except ImportError:
        ray = None
        print("ray not installed: pip install 'spdl[ray]' (skipping the Ray row)")
    for policy in ("ect", "replay"):
        for label, workers, address in executors:
            started = time.perf_counter()
            (result,) = execute(model, [policy], args.episodes, 0, options=options, workers=workers, ray=address,
                                plans=plans)
            wall = time.perf_counter() - started
            makespans = [(e.index, e.makespan) for e in result.episodes]
            same = reference.setdefault(policy, makespans) == makespans
            rows.append({"policy": policy, "executor": label, "episodes": args.episodes, "seconds": wall,
                         "episodes_per_second": args.episodes / wall, "identical": same,
                         "mean": result.summary()["mean"]})
            print(f"{policy:7s} {label:16s} {args.episodes / wall:8.1f} episodes/s  ({wall:.1f} s, identical {same})")
    if ray is not None and ray.is_initialized():
        ray.shutdown()
    for row in rows:
        base = next(r for r in rows if r["policy"] == row["policy"] and r["executor"] == "1 worker")
        row["speedup"] = base["seconds"] / row["seconds"]
    started = time.perf_counter()
    replay, replan = execute(model, ["replay", "replan"], args.replan_episodes, 0, options=options, plans=plans)
    wall = time.perf_counter() - started
    # episodes that plan inside (seconds each): where a second worker matters most
    (replan2,) = execute(model, ["replan"], args.replan_episodes, 0, options=options, workers=2, plans=plans)
    same = [(e.index, e.makespan) for e in replan.episodes] == [(e.index, e.makespan) for e in replan2.episodes]
    for label, result, identical in (("1 worker", replan, True), ("2 local workers", replan2, same)):
        rows.append({"policy": "replan", "executor": label, "episodes": args.replan_episodes,
                     "seconds": result.seconds, "episodes_per_second": args.replan_episodes / result.seconds,
                     "identical": identical, "mean": result.summary()["mean"],
                     "speedup": replan.seconds / result.seconds})
        print(f"replan  {label:16s} {args.replan_episodes / result.seconds:8.2f} episodes/s  ({result.seconds:.1f} s, "
              f"identical {identical}, speed-up {replan.seconds / result.seconds:.2f})")
    s_replay, s_replan = replay.summary(), replan.summary()
    overhead = {
        "episodes": args.replan_episodes, "replan_time": args.replan_time, "threshold": args.threshold,
        "replans_per_episode": s_replan["replans_per_episode"], "seconds_per_replan": s_replan["seconds_per_replan"],
        "replay_seconds_per_episode": replay.seconds / args.replan_episodes,
        "replan_seconds_per_episode": replan.seconds / args.replan_episodes,
        "replay_mean": s_replay["mean"], "replan_mean": s_replan["mean"], "wall": wall,
    }
    print(f"replan: {overhead['replans_per_episode']:.1f} replans/episode, {overhead['seconds_per_replan']:.3f} s per "
          f"replan; {overhead['replan_seconds_per_episode']:.2f} s per episode against "
          f"{overhead['replay_seconds_per_episode']:.3f} s for replay")
    Path(args.out).write_text(json.dumps({"throughput": rows, "replan": overhead}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
