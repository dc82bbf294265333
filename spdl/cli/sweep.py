"""``spdl sweep FILE -D NAME=VALUES ...``: every design point solved (or executed), one row each
(:mod:`spdl.execution.sweep`)."""

from __future__ import annotations

import csv
import io
import sys

from spdl.cli.common import (
    EXIT_ERRORS,
    EXIT_OK,
    CommandFailed,
    UsageError,
    check_output_path,
    duration_arg,
    episodes_arg,
    message,
    print_json,
    print_table,
    read_source,
    refuse_replacing_inputs,
    report,
    save_figure,
    seed_arg,
    significant,
    workers_arg,
)
from spdl.cli.execute import budget_arg


def cmd_sweep(args) -> int:
    from spdl import api
    from spdl.execution.execute import POLICIES
    from spdl.execution.sweep import SweepOptions, design_points, pareto, sweep

    vary = list(getattr(args, "define", None) or []) + list(args.vary or [])
    if not vary:
        raise UsageError("give at least one `-D NAME=VALUES` to sweep (e.g. -D n_arms=1..4 -D speed=0.5,1,2)")
    try:
        points = design_points(vary)
    except ValueError as failure:
        raise UsageError(str(failure)) from None
    if args.execute and args.execute not in POLICIES:
        raise UsageError(f"unknown policy `{args.execute}`; use {', '.join(POLICIES)}")
    if args.plot:
        refuse_replacing_inputs({"--plot": args.plot}, {"FILE": args.file})
        check_output_path(args.plot, (".png", ".svg", ".pdf"), option="--plot", what="a")
    source = read_source(args.file)
    if source.text is None:
        report(args, source.diagnostics, {})
        return EXIT_ERRORS
    spec = SweepOptions(method=args.method, time_limit=args.time_limit, duration=args.duration, execute=args.execute,
                        episodes=args.episodes, seed=args.seed,
                        replan_time=args.replan_time).spec(source.text, source.name, api.solve)  # as spdl.sweep()
    from spdl.execution.executor import PoolStartError, RayUnavailable

    try:
        results = sweep(spec, points, workers=args.workers, ray=args.ray)
    except (RayUnavailable, PoolStartError) as failure:  # no cluster, no [ray] extra: say what to do, exit 1
        raise CommandFailed(str(failure)) from None
    front = pareto(results)
    names = list(points[0]) if points else []
    # the first point with errors in the model: its diagnostics, located (in the file or in <-D NAME>)
    broken = next((p for p in results if p.status == "error" and p.diagnostics), None)
    if broken is not None:
        from spdl.lang.expand import override_file, override_source

        sources = {source.name: source.text}
        sources.update({override_file(n): override_source(n, v) for n, v in broken.params.items()})
        message(f"point {', '.join(f'{n}={v}' for n, v in broken.params.items())}:")
        report(args, broken.diagnostics, sources)
    units = next((p.units for p in results if p.units), None) or {"time": "s", "energy": "J"}
    measured = [f"makespan [{units['time']}]", f"travel [{units['time']}]", f"energy [{units['energy']}]"]
    if args.format == "json":
        print_json({"file": args.file, "method": None if args.execute else args.method, "execute": args.execute,
                    "units": {"makespan": units["time"], "travel": units["time"], "energy": units["energy"]},
                    "points": [{**p.to_dict(), "pareto": f} for p, f in zip(results, front, strict=True)]})
    elif args.format == "csv":  # 6 significant digits: enough to compare points, none of a float's noise
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow([*names, *measured, "robots", "status", "pareto"])
        for p, f in zip(results, front, strict=True):
            writer.writerow([*(p.params[n] for n in names),
                             *("" if v is None else significant(v, 6) for v in (p.makespan, p.travel, p.energy)),
                             p.robots, p.status, int(f)])
        sys.stdout.write(out.getvalue())
    else:
        rows = [[*(p.params[n] for n in names), significant(p.makespan), significant(p.travel), significant(p.energy),
                 str(p.robots if p.robots is not None else "-"), (p.status or "") + (f": {p.error}" if p.error else ""),
                 "*" if f else ""] for p, f in zip(results, front, strict=True)]
        what = f"mean makespan under {args.execute} ({args.episodes} episodes)" if args.execute else f"{args.method}"
        print_table(args, f"{len(results)} design points of {args.file}: {what}",
                    (*names, *measured, "robots", "status", "pareto"), rows,
                    justify=("left",) * len(names) + ("right",) * 4)
    if args.plot:
        plot_pareto(args.plot, results, front, names, units)
        message(f"wrote {args.plot}")
    return EXIT_OK if all(p.makespan is not None for p in results) else EXIT_ERRORS


def plot_pareto(path: str, results, front, names, units: dict[str, str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    use_energy = any(p.energy for p in results)
    for p, f in zip(results, front, strict=True):
        if p.makespan is None:
            continue
        y = (p.energy if use_energy else p.robots) or 0
        ax.scatter([p.makespan], [y], color="tab:red" if f else "tab:gray", zorder=3)
        ax.annotate(", ".join(f"{n}={p.params[n]}" for n in names), (p.makespan, y), fontsize=7,
                    xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel(f"makespan [{units['time']}]")
    ax.set_ylabel(f"energy [{units['energy']}]" if use_energy else "robots")
    ax.set_title("design points (red: Pareto front)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=120)  # atomically, a failure a one-line error
    finally:
        plt.close(fig)


def add_commands(command) -> None:
    p = command("sweep", cmd_sweep, "solve or execute every combination of parameter values",
                "Sweep design points: every combination of the values given with -D NAME=VALUES (a,b,c; a..b "
                "inclusive; a..b:step) solved with --method or executed with --execute POLICY, in a table "
                "(or CSV, JSON) with makespan, travel and energy, and a Pareto plot. See docs/uncertainty.md.")
    p.add_argument("file", metavar="FILE", help="a .spd file")
    p.add_argument("-V", "--vary", action="append", metavar="NAME=VALUES",
                   help="a parameter and its values (repeatable; also given as -D)")
    p.add_argument("--method", default="cpsat", metavar="NAME", help="solve method per point (default cpsat)")
    p.add_argument("--execute", metavar="POLICY", help="execute each point under this policy instead of solving")
    p.add_argument("-n", "--episodes", type=episodes_arg, default=20, metavar="N", help="episodes per point with --execute")
    p.add_argument("--time-limit", type=budget_arg, default=5.0, metavar="S", help="seconds per solve (default 5)")
    p.add_argument("--replan-time", type=budget_arg, default=0.5, metavar="S", help="with --execute replan")
    p.add_argument("--duration", type=duration_arg, default="mean", metavar="STAT", help="mean (default) or pNN")
    p.add_argument("--seed", type=seed_arg, default=0, metavar="S",
                   help="the seed of each point's solve, and of its episodes with --execute (default 0)")
    p.add_argument("-j", "--workers", type=workers_arg, default=1, metavar="K", help="local worker processes")
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="run the points on Ray: local, auto or an address")
    p.add_argument("--plot", metavar="FILE", help="a Pareto plot (makespan against energy) to .png, .svg or .pdf")
    p.add_argument("--format", choices=("text", "csv", "json"), default="text",
                   help="text (a table, default), csv (one row per point) or json, on standard output")
