"""``spdl solve`` (a registered solve method; ``--list`` shows them), ``verify`` and ``import``."""

from __future__ import annotations

import os
import sys
import time

from spdl.cli.common import (
    EXIT_ERRORS,
    EXIT_INTERNAL,
    EXIT_OK,
    STDIN,
    CommandFailed,
    Output,
    Reported,
    UsageError,
    check_output_path,
    console,
    count_arg,
    duration_arg,
    load_with_state,
    message,
    num,
    objective_arg,
    print_diagnostics,
    print_json,
    print_table,
    read_json,
    read_source,
    reason,
    report,
    rounding_text,
    seconds_arg,
    seed_arg,
    stderr,
)
from spdl.diagnostics import SpdlError

GANTT_SUFFIXES = (".png", ".svg")
SCHEDULE_SUFFIXES = (".json",)


# ------------------------------------------------------------------ solve
def cmd_solve(args) -> int:
    from spdl import api

    check_output_path(args.output, SCHEDULE_SUFFIXES, what="a")
    if args.gantt is not None:
        _check_gantt(args.gantt)
    loaded = load_with_state(args)
    if loaded is None:
        return EXIT_ERRORS
    model, sources, snapshot = loaded
    progress = None
    if args.format == "text":
        started = time.perf_counter()
        criterion = (args.objective or list(model.objective) or ["makespan"])[0]

        def progress(seconds: float, value: float) -> None:
            message(f"{time.perf_counter() - started:7.2f} s  {criterion} {num(value)}")
            stderr().flush()

    try:
        schedule = api.solve(model, args.method, time_limit=args.time_limit, workers=args.workers, seed=args.seed,
                             duration=args.duration, objective=args.objective, on_solution=progress)
    except api.ArgumentError as failure:
        raise UsageError(str(failure)) from None
    except api.InvalidScheduleError as failure:
        message(f"internal error: the {failure.method} schedule fails verification (please report this):")
        for v in failure.violations:
            message(f"  {v}")
        return EXIT_INTERNAL
    except SpdlError as failure:  # infeasible, no schedule within the limit, nothing to schedule: say why
        report(args, failure.diagnostics, sources)
        return EXIT_ERRORS
    if snapshot is not None and not schedule.time:
        schedule = schedule.model_copy(update={"time": snapshot.time})
    if args.format == "json":
        sys.stdout.write(schedule.model_dump_json(indent=2) + "\n")
        sys.stdout.flush()
    else:
        _print_schedule(args, model, schedule)
    if args.output is not None:
        Output(args.output).write_text(schedule.model_dump_json(indent=2))
    if args.gantt is not None:
        _write_gantt(model, schedule, args.gantt)
    return EXIT_OK


def _print_schedule(args, model, schedule) -> None:
    from spdl.semantics.timing import Timing

    unit = model.units.time
    rows = []
    for job in sorted(schedule.jobs, key=lambda j: (j.start, j.end, j.job)):
        robots = ", ".join(f"{op}={robot}" for op, robot in job.robots.items())
        rows.append((job.job, job.plan, robots, num(job.start), num(job.end)))
    title = f"schedule of {model.name}" if model.name else "schedule"
    if rows:
        print_table(args, title, ("job", "plan", "robots", "start", "end"), rows, justify=("left",) * 3 + ("right",) * 2)
    else:
        console(args).print(f"{title}: nothing left to do")
    print()
    criteria = args.objective or list(model.objective) or ["makespan"]
    facts = [("makespan", f"{num(schedule.makespan)} {unit}"), ("status", schedule.status)]
    if schedule.objective is not None:
        criterion = criteria[0] if schedule.method == "cpsat" else "makespan"
        facts.append(("objective", f"{num(schedule.objective)} ({criterion})"))
    if schedule.lower_bound is not None:
        facts.append(("lower bound", num(schedule.lower_bound)))
    if schedule.gap is not None:
        facts.append(("gap", f"{schedule.gap * 100:.1f} %"))
    facts.append(("method", schedule.method or args.method))
    if schedule.duration != "mean":
        facts.append(("durations", f"{schedule.duration} of each distribution"))
    if schedule.time:
        facts.append(("from", f"{num(schedule.time)} {unit} (the snapshot's time)"))
    rounding = Timing(model, schedule.duration, schedule.tick).rounding
    if rounding > 1e-9:
        facts.append(("note", rounding_text(rounding, schedule.tick, unit)))
    print_table(args, None, ("", ""), facts, header=False)


def _check_gantt(path: str) -> None:
    import importlib.util

    check_output_path(path, GANTT_SUFFIXES, option="--gantt", what="a")
    if importlib.util.find_spec("matplotlib") is None:
        raise CommandFailed("the Gantt chart needs matplotlib: pip install 'spdl[plot]'")


def _write_gantt(model, schedule, path: str) -> None:
    from spdl.scheduling.gantt import plot_gantt

    try:
        plot_gantt(model, schedule, path)
    except RuntimeError as failure:  # matplotlib is missing
        raise CommandFailed(str(failure)) from None
    except ValueError as failure:
        raise UsageError(str(failure)) from None
    except OSError as failure:
        raise CommandFailed(f"cannot write {path}: {reason(failure)}") from None


def methods_text() -> str:
    """Every solve method with its description and options (from the registry)."""
    from spdl import backends

    lines = []
    for method in backends.solve_methods():
        lines.append(f"{method.name}: {backends.method_description(method)}")
    for failed in backends.load_errors():
        lines.append(f"(warning: {failed})")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ verify
def cmd_verify(args) -> int:
    from spdl import api

    loaded = load_with_state(args)
    if loaded is None:
        return EXIT_ERRORS
    model, _sources, _ = loaded
    try:
        schedule, _found = read_json(args, args.schedule, {}, "E702", "schedule", api.parse_schedule)
    except Reported:
        return EXIT_ERRORS
    violations = api.verify(model, schedule)
    if args.format == "json":
        print_json({"valid": not violations, "violations": [v.to_dict() for v in violations]})
        return EXIT_ERRORS if violations else EXIT_OK
    unit = model.units.time
    if not violations:
        jobs = len(schedule.jobs)
        print(f"valid: {jobs} job{'s' if jobs != 1 else ''}, makespan {num(schedule.makespan)} {unit}")
        return EXIT_OK
    for v in violations:
        print(f"invalid [{v.rule}] {v.message}")
        details = []
        if v.jobs:
            details.append("jobs: " + ", ".join(v.jobs))
        if v.robots:
            details.append("robots: " + ", ".join(v.robots))
        if v.times:
            details.append("times: " + ", ".join(f"{num(t)} {unit}" for t in v.times))
        if details:
            print("    " + "; ".join(details))
    print(f"{len(violations)} violation{'s' if len(violations) != 1 else ''}")
    return EXIT_ERRORS


# ------------------------------------------------------------------ import
def cmd_import(args) -> int:
    from pathlib import Path

    from spdl.lang.importers import import_fjsp, import_jsp

    check_output_path(args.output, (".spd",), what="an")
    source = read_source(args.file)
    if source.text is None:
        print_diagnostics(args, source.diagnostics, {})
        return EXIT_ERRORS
    name = args.name or (Path(source.name).stem if args.file != STDIN else args.kind)
    importer = import_jsp if args.kind == "jsp" else import_fjsp
    try:
        text = importer(source.text, name, source.name)
    except SpdlError as failure:
        sources = {source.name: source.text, os.path.normpath(source.name): source.text}
        print_diagnostics(args, failure.diagnostics, sources)
        return EXIT_ERRORS
    Output(args.output).write_text(text)
    return EXIT_OK


def add_commands(command) -> None:
    from spdl import backends
    from spdl.cli.compile import ListAction

    methods = backends.methods()
    described = "; ".join(f"{m.name}: {backends.method_description(m)}" for m in backends.solve_methods())
    p = command("solve", cmd_solve, "schedule a model (CP-SAT or a dispatcher)",
                "Check a model and schedule it with a solve method: CP-SAT (default; improving solutions are shown "
                "as they are found) or a dispatching heuristic (`spdl solve --list`). Every schedule is verified "
                "before it is printed. Exit 0 with a schedule, 1 when the model has errors or is infeasible "
                "(the diagnostics say why).")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-m", "--method", choices=methods, default="cpsat", metavar="METHOD",
                   help=f"the solve method (default cpsat): {described}")
    p.add_argument("--list", action=ListAction, text=methods_text, help="list the solve methods and exit")
    p.add_argument("--time-limit", type=seconds_arg, default=10.0, metavar="S",
                   help="seconds CP-SAT may take in all (default 10)")
    p.add_argument("--workers", type=count_arg, default=2, metavar="N", help="CP-SAT search workers (default 2)")
    p.add_argument("--seed", type=seed_arg, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--duration", type=duration_arg, default="mean", metavar="STAT",
                   help="which statistic of each duration distribution to schedule with: mean (default) or "
                        "a percentile p1..p99, e.g. p90")
    p.add_argument("--objective", type=objective_arg, metavar="CRITERIA",
                   help="criteria to minimise in order, comma-separated: makespan, weighted_completion, travel "
                        "(default: the model's `objective`)")
    p.add_argument("--state", metavar="SNAPSHOT.json",
                   help="replan from a snapshot: jobs done or in progress, robots moved or down")
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="text (a table, default) or json (the schedule as JSON) on standard output")
    p.add_argument("-o", "--output", metavar="SCHEDULE.json", help="also write the schedule as JSON here")
    p.add_argument("--gantt", metavar="CHART", help="also draw a Gantt chart: a .png or .svg file (needs matplotlib)")

    p = command("verify", cmd_verify, "check a schedule against a model",
                "Check that a schedule (JSON, as `spdl solve -o` writes) is valid for a model: every job once, "
                "robots able and free, precedence, continuity, releases, deadlines, energy. "
                "Exit 0 when it is valid, 1 when it is not (every violation is listed) or cannot be read.")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("schedule", metavar="SCHEDULE.json", help="the schedule to check")
    p.add_argument("--state", metavar="SNAPSHOT.json", help="check against the model after this snapshot")
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="text (default) or json: {\"valid\": ..., \"violations\": [...]}")

    p = command("import", cmd_import, "import a job-shop benchmark as a model",
                "Convert a benchmark instance to .spd text: jsp (OR-Library job shop, e.g. ft06) or "
                "fjsp (Brandimarte flexible job shop, .fjs).")
    p.add_argument("kind", choices=("jsp", "fjsp"), help="the benchmark format")
    p.add_argument("file", metavar="FILE", help="the benchmark file, or - for standard input")
    p.add_argument("-o", "--output", metavar="OUT.spd", help="write here instead of standard output")
    p.add_argument("--name", help="the model's name (default: the file's name)")
