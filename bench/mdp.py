"""MDP backend benchmark: models of growing size.

For each model: states, choices, transitions, build and solve time, peak memory
(the resident set of a fresh process per model), and — when stormpy is
installed — Storm's time on the exported DRN (parsing, and model checking
``Rmin=? [F "done"]``) and the ratio of our solve time to Storm's check time.

    python bench/mdp.py                 # the default ladder
    python bench/mdp.py --jobs 2 4 6    # chosen sizes
    python bench/mdp.py --format json
    python bench/mdp.py --against ../old-checkout --repeat 2   # the same sizes with another tree's spdl

Each size runs in its own process (``--one``) so the peak memory is its own; ``states/s`` is states over
build seconds. ``--warm`` builds a one-job model first in that process, so that the first build's imports
(scipy, networkx) are left out of the build time. ``--against PATH`` runs each size with the spdl of the
checkout at PATH right before this tree's (same models, same conditions) and prints both and the speed-up;
``--repeat N`` runs each N times and keeps the fastest build.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DURATIONS = ["normal(4, 1) s", "uniform(2, 6) s", "triangular(2, 3, 6) s", "{2: 0.5, 4: 0.3, 7: 0.2} s"]


def model_text(jobs: int, robots: int = 3) -> str:
    """``jobs`` jobs on a 6 m line, ``robots`` robots, stochastic durations (robot 0's weld with minor
    and major failures), a precedence ladder (``j[i] -> j[i+2]``) and a two-robot job every fourth."""
    lines = ["model bench { tick = 1 s; }", "operation grasp, weld;"]
    for r in range(robots):
        grasp = DURATIONS[r % len(DURATIONS)]
        weld = DURATIONS[(r + 1) % len(DURATIONS)]
        failure = ", minor(0.1, uniform(1, 2) s), major(0.1)" if r == 0 else ""  # restarts: cycles with --restarts loop
        lines.append(f"robot r{r} {{ at = ({2 * r}, 0); speed = 2 m/s; can grasp = {grasp}; can weld = {weld}{failure}; }}")
    for j in range(jobs):
        plan = "plan { grasp, weld }" if j % 4 == 3 and robots >= 2 else "plan { grasp } plan { weld }"
        lines.append(f"job j{j} {{ at = ({(3 * j) % 7}, 0); {plan} }}")
    for j in range(jobs - 2):
        lines.append(f"precedence j{j} -> j{j + 2};")
    return "\n".join(lines)


def one(jobs: int, robots: int, commit: str, restarts: str, storm: bool, warm: bool = False) -> dict:
    import spdl
    from spdl.mdp.build import MdpOptions, build
    from spdl.mdp.export import write_drn
    from spdl.mdp.solve import solve

    options = MdpOptions(commit=commit, restarts=restarts, max_states=20_000_000, progress=False)
    if warm:  # the first build's imports and caches, on a one-job model
        build(spdl.loads(model_text(1, robots)), options, force=True)
    model = spdl.loads(model_text(jobs, robots))
    mdp = build(model, options, force=True)
    solution = solve(mdp)
    row = {"jobs": jobs, "robots": robots, "commit": commit, "restarts": restarts, "states": mdp.n_states,
           "choices": mdp.n_choices, "transitions": mdp.n_transitions, "bound": mdp.estimate.states,
           "build_s": round(mdp.build_seconds, 3), "states_per_s": round(mdp.n_states / max(mdp.build_seconds, 1e-9)),
           "solve_s": round(solution.seconds, 4), "method": solution.method, "value": solution.value(),
           "spdl": str(Path(spdl.__file__).resolve().parents[1])}
    row["peak_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    if storm:
        try:
            import stormpy
        except ImportError:
            return row
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "m.drn")
            write_drn(mdp, path)
            started = time.perf_counter()
            smodel = stormpy.build_model_from_drn(path)
            parsed = time.perf_counter()
            prop = stormpy.parse_properties('Rmin=? [F "done"]')[0]
            env = stormpy.Environment()
            env.solver().min_max().precision = stormpy.Rational("1e-10")
            result = stormpy.model_checking(smodel, prop, environment=env)
            checked = time.perf_counter()
            row["storm_parse_s"] = round(parsed - started, 4)
            row["storm_check_s"] = round(checked - parsed, 4)
            row["storm_value"] = result.get_value(smodel.initial_states[0])
            row["solve_vs_storm"] = round(solution.seconds / max(checked - parsed, 1e-6), 2)
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, nargs="*", default=[2, 3, 4, 5, 6, 7])
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--commit", choices=("early", "ready"), default="ready")
    parser.add_argument("--restarts", choices=("fold", "loop"), default="fold")
    parser.add_argument("--no-storm", action="store_true")
    parser.add_argument("--format", choices=("text", "json"), default="text")
    parser.add_argument("--warm", action="store_true", help="leave the first build's imports out of the build time")
    parser.add_argument("--against", metavar="PATH", help="also run each size with the spdl of the checkout at PATH")
    parser.add_argument("--repeat", type=int, default=1, metavar="N", help="run each size N times, keep the fastest")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--spdl", help=argparse.SUPPRESS)  # the checkout whose spdl --one imports
    args = parser.parse_args()
    if args.one is not None:
        if args.spdl:
            sys.path.insert(0, str(Path(args.spdl).resolve()))
        print(json.dumps(one(args.one, args.robots, args.commit, args.restarts, not args.no_storm, args.warm)))
        return 0
    if args.against and not (Path(args.against) / "spdl" / "mdp" / "build.py").is_file():
        parser.error(f"--against: no spdl checkout at {args.against}")
    rows = []
    for jobs in args.jobs:
        cmd = [sys.executable, __file__, "--one", str(jobs), "--robots", str(args.robots), "--commit", args.commit,
               "--restarts", args.restarts]
        cmd += (["--no-storm"] if args.no_storm else []) + (["--warm"] if args.warm else [])
        trees = [args.against, None] if args.against else [None]
        best: dict[str | None, dict] = {}
        for _ in range(max(1, args.repeat)):
            for tree in trees:  # one right after the other, same model
                out = subprocess.run(cmd + (["--spdl", tree] if tree else []), capture_output=True, text=True,
                                     check=True).stdout.strip().splitlines()[-1]
                row = json.loads(out)
                if tree not in best or row["build_s"] < best[tree]["build_s"]:
                    best[tree] = row
        row = best[None]
        if args.against:
            other = best[args.against]
            row["against"] = {k: other[k] for k in ("spdl", "build_s", "states_per_s", "solve_s", "peak_mib")}
            row["speedup"] = round(other["build_s"] / max(row["build_s"], 1e-9), 2)
            row["same"] = all(row[k] == other[k] for k in ("states", "choices", "transitions", "value"))
        rows.append(row)
        if args.format == "text":
            _print_row(row, header=len(rows) == 1)
    if args.format == "json":
        print(json.dumps(rows, indent=2))
    return 0


def _print_row(row: dict, header: bool) -> None:
    cols = [("jobs", 4), ("states", 10), ("choices", 10), ("transitions", 12), ("build_s", 9), ("states/s", 9),
            ("solve_s", 9), ("peak_mib", 9), ("storm_parse_s", 14), ("storm_check_s", 14), ("solve_vs_storm", 15),
            ("value", 10)]
    if "against" in row:  # the other checkout's build, its states/s, and the speed-up
        cols[6:6] = [("against_build_s", 16), ("against_states/s", 17), ("speedup", 8), ("same", 5)]
    if header:
        print(f"commit={row['commit']} restarts={row['restarts']} robots={row['robots']}"
              + (f"; against {row['against']['spdl']}" if "against" in row else ""))
        print(" ".join(name.rjust(width) for name, width in cols))
    flat = dict(row, **{"states/s": row.get("states_per_s", "-")})
    if "against" in row:
        flat["against_build_s"] = row["against"]["build_s"]
        flat["against_states/s"] = row["against"]["states_per_s"]
        flat["same"] = "yes" if row["same"] else "NO"
    cells = []
    for name, width in cols:
        v = flat.get(name, "-")
        if isinstance(v, float):
            v = f"{v:.4g}"
        elif isinstance(v, int):
            v = f"{v:,}"
        cells.append(str(v).rjust(width))
    print(" ".join(cells), flush=True)


if __name__ == "__main__":
    sys.exit(main())
