"""``spdl simulate FILE``: policies episode after episode in the Gymnasium environment
(the gym backend's :meth:`simulate` does the work; Gymnasium is imported only when the command runs).

The policies are the registry's (:mod:`spdl.registry`): ``--policy`` choices and ``--help`` read it.
A plan-based policy (``cpsat``) replays its schedule exactly (``commit="early"``) unless ``--commit idle``
asks for the online rule; the table's ``commit`` column says which rule each row ran under.
"""

from __future__ import annotations

import sys

from spdl import registry
from spdl.cli.common import (
    EXIT_ERRORS,
    EXIT_OK,
    CommandFailed,
    UsageError,
    episodes_arg,
    load_model,
    print_json,
    print_table,
    report,
    seconds_arg,
    seed_arg,
    significant,
    workers_arg,
)
from spdl.cli.execute import policies_arg, ray_arg, too_many
from spdl.diagnostics import SpdlError

#: the policies run when ``--policy`` is not given
DEFAULT = "random,greedy,ect"


def cmd_simulate(args) -> int:
    from spdl import backends

    names = policies_arg(args.policy, "simulate", DEFAULT, args.commit)
    too_many(args.episodes, len(names))
    loaded = load_model(args, args.file)
    if loaded is None:
        return EXIT_ERRORS
    model, sources = loaded
    options = dict(query=args.query, jobs=args.jobs, scenario=args.scenario, durations=args.durations,
                   time_limit=args.time_limit, workers=args.workers, ray=args.ray, commit=args.commit)
    # the gym backend itself, not spdl.simulate: the API takes no commit rule yet
    gym = backends.get("gym")
    show = args.format == "text" and sys.stderr.isatty()
    try:
        if show:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                          console=Console(stderr=True), transient=True) as bar:
                task = bar.add_task("simulating", total=len(names) * args.episodes)

                def progress(name: str) -> None:
                    bar.update(task, advance=1, description=f"simulating {name}")

                results = gym.simulate(model, names, args.episodes, args.seed,  # type: ignore[attr-defined]
                                       progress=progress, **options)
        else:
            results = gym.simulate(model, names, args.episodes, args.seed, **options)  # type: ignore[attr-defined]
    except backends.OptionError as failure:
        raise UsageError(str(failure)) from None
    except SpdlError as failure:
        report(args, failure.diagnostics, sources)
        return EXIT_ERRORS
    except Exception as failure:  # the MDP cannot express this env (e.g. a small visible window): say what to change
        from spdl.execution.executor import PoolStartError, RayUnavailable
        from spdl.mdp.build import MdpError

        if isinstance(failure, MdpError | RayUnavailable | PoolStartError):  # no cluster, no [ray] extra: what to do
            raise CommandFailed(str(failure)) from None
        raise
    unit = model.units.time
    if args.format == "json":
        print_json({"model": model.name, "episodes": args.episodes, "seed": args.seed, "query": args.query,
                    "durations": args.durations, "time_unit": unit, "policies": [s.to_dict() for s in results]})
        return EXIT_OK
    rows = []
    for s in results:
        d = s.summary()
        row = [s.policy, s.commit, str(len(s.makespans))] + [significant(d[k]) for k in ("mean", "std", "min", "p5", "p50", "p95", "max")]
        if s.failures:
            row[2] += f" ({s.failures} stuck)"
        rows.append(row)
    title = f"makespan [{unit}] over {args.episodes} episodes of {model.name or args.file}, seed {args.seed}, query {args.query}"
    print_table(args, title, ("policy", "commit", "episodes", "mean", "std", "min", "p5", "p50", "p95", "max"),
                rows, justify=("left", "left") + ("right",) * 8)
    for s in results:
        for why in getattr(s, "reasons", None) or []:
            print(f"{s.policy}: stuck: {why}")
        if s.optimal is not None:
            print(f"cpsat: {s.optimal} of {s.solves} solves proven optimal (time limit {args.time_limit:g} s each)")
    return EXIT_OK if not any(s.failures for s in results) else EXIT_ERRORS


def add_commands(command) -> None:
    p = command("simulate", cmd_simulate, "run policies in the Gymnasium environment",
                "Run policies episode after episode in the environment of a model (spdl/Assembly-v0; "
                "a new project per episode when the model has a scenario) and print makespan statistics. "
                "cpsat solves each project offline (full knowledge) and replays the schedule exactly (commit early) "
                "unless --commit idle asks for the online rule. See docs/backends/gym.md.")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-p", "--policy", action="append", metavar="NAME",
                   help=f"{', '.join(registry.names('simulate'))}; repeat or comma-separate (default: {DEFAULT}). "
                        f"{registry.help_text('simulate')}")
    p.add_argument("--commit", choices=registry.COMMITS, default=None,
                   help="when robots may be committed: idle (the online rule) or early (ahead, while busy); "
                        "default: each policy's own (a plan early, replayed exactly; the rules and mdp idle)")
    p.add_argument("-n", "--episodes", type=episodes_arg, default=100, metavar="N", help="episodes per policy (default 100)")
    p.add_argument("--seed", type=seed_arg, default=0, metavar="S", help="episode e is reset with seed S + e (default 0)")
    p.add_argument("--query", choices=("step", "event"), default="event",
                   help="ask the policy every tick (step) or only when a decision exists (event, default)")
    p.add_argument("--jobs", choices=("auto", "model", "scenario"), default="auto",
                   help="the model's jobs or projects sampled from its scenario (default auto: the scenario if no jobs)")
    p.add_argument("--scenario", metavar="NAME", help="which scenario to sample (default: the first)")
    p.add_argument("--durations", default="sample", metavar="STAT",
                   help="sample (stochastic, default), or a statistic: mean or a percentile pNN such as p90 (deterministic)")
    p.add_argument("--time-limit", type=seconds_arg, default=10.0, metavar="S",
                   help="seconds per CP-SAT solve for --policy cpsat (default 10)")
    p.add_argument("-j", "--workers", type=workers_arg, default=1, metavar="K",
                   help="local worker processes for the episodes (default 1: in this process; same results)")
    p.add_argument("--ray", type=ray_arg, default=None, metavar="ADDRESS",
                   help="run the episodes on Ray (pip install 'spdl[ray]'): local, auto, or a cluster address")
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="text (a table, default) or json (statistics and every makespan)")
