"""The ``spdl`` command line.

Exit codes (every command):

* 0 — success (warnings allowed);
* 1 — the input has errors (diagnostics were printed), or ``fmt --check`` found files to reformat;
* 2 — usage errors: bad arguments, an unknown or unavailable target;
* 3 — an internal error (a bug in spdl; please report it).

Results go to stdout, diagnostics and messages to stderr; machine-readable
diagnostics (``check --format json|sarif|github``) go to stdout, and so do the
errors of a ``compile``, ``solve`` or ``verify`` run with ``--format json``.
``solve`` reports each improving CP-SAT solution on stderr while it searches.

Commands: ``check``, ``fmt``, ``compile`` (``--target json|cpsat``), ``schema``,
``graph``, ``solve`` (CP-SAT or a dispatcher; every schedule is verified before
it is printed), ``verify`` (a schedule file against a model) and ``import``
(job-shop benchmarks as ``.spd``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TextIO

from spdl import __version__
from spdl.diagnostics import Diagnostic, Span, SpdlError
from spdl.lang.render import FORMATS

STDIN = "-"
STDIN_NAME = "<stdin>"

EXIT_OK = 0
EXIT_ERRORS = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """Reported as ``error: <message>`` with exit code 2."""


# ------------------------------------------------------------------ input
@dataclass
class Source:
    """One input: its name in diagnostics and its text (``None`` when it could not be read)."""

    arg: str
    name: str
    text: str | None
    diagnostics: list[Diagnostic] = field(default_factory=list)


def read_source(arg: str) -> Source:
    """Read a path, or stdin for ``-``; a failure becomes an E501 diagnostic."""
    if arg == STDIN:
        if sys.stdin is None:
            return Source(arg, STDIN_NAME, None, [Diagnostic("E501", f"cannot read {STDIN_NAME}: there is no standard input")])
        try:
            data = sys.stdin.buffer.read() if hasattr(sys.stdin, "buffer") else sys.stdin.read()
        except OSError as error:
            return Source(arg, STDIN_NAME, None, [Diagnostic("E501", f"cannot read {STDIN_NAME}: {_reason(error)}")])
        return _decode(arg, STDIN_NAME, data)
    try:
        with open(arg, "rb") as handle:
            data = handle.read()
    except FileNotFoundError:
        return Source(arg, arg, None, [Diagnostic("E501", f"file not found: {arg}")])
    except OSError as error:
        return Source(arg, arg, None, [Diagnostic("E501", f"cannot read {arg}: {_reason(error)}")])
    return _decode(arg, arg, data)


def _decode(arg: str, name: str, data: bytes | str) -> Source:
    if isinstance(data, str):
        return Source(arg, name, data.removeprefix("\ufeff"))
    try:
        return Source(arg, name, data.decode("utf-8-sig"))
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        return Source(arg, name, None, [Diagnostic("E501", f"cannot read {name}: it is not UTF-8 text "
                                                           f"(invalid byte on line {line})")])


def _reason(error: OSError) -> str:
    if isinstance(error, IsADirectoryError):
        return "it is a directory"
    if isinstance(error, PermissionError):
        return "permission denied"
    return error.strerror or str(error)


def _sources_of(compilation, source: Source) -> dict[str, str]:
    """Every file's text by the name diagnostics use (the root and its includes)."""
    sources = {source.name: source.text or ""}
    if not source.name.startswith("<"):
        sources[os.path.normpath(source.name)] = source.text or ""
    for path, file in compilation.expanded.files.items():
        if getattr(file, "source", None):
            sources.setdefault(path, file.source)
    return sources


def _compile(source: Source):
    from spdl.api import compile_source

    compilation = compile_source(source.text or "", source.name)
    return compilation, _sources_of(compilation, source)


# ----------------------------------------------------------------- output
class Output:
    """Where a command's result goes: a file (``-o``) or stdout."""

    def __init__(self, path: str | None):
        self.path = None if path in (None, STDIN) else path

    def write_text(self, text: str) -> None:
        if not text.endswith("\n"):
            text += "\n"
        if self.path is None:
            sys.stdout.write(text)
            sys.stdout.flush()
            return
        try:
            with open(self.path, "w", encoding="utf-8", newline="") as handle:
                handle.write(text)
        except OSError as error:
            raise CommandFailed(f"cannot write {self.path}: {_reason(error)}") from None


class CommandFailed(Exception):
    """Reported as ``error: <message>`` with exit code 1."""


def _stderr() -> TextIO:
    return sys.stderr


def _color(args) -> bool | None:
    return {"always": True, "never": False}.get(getattr(args, "color", "auto"))


def _print_diagnostics(args, diagnostics: list[Diagnostic], sources: dict[str, str]) -> None:
    """Diagnostics for people, on stderr (a clean run prints nothing)."""
    if not diagnostics:
        return
    from spdl.lang.render import print_text

    print_text(diagnostics, sources, _stderr(), color=_color(args))


def _message(text: str) -> None:
    print(text, file=_stderr())


def _error(text: str) -> None:
    _message(f"error: {text}")


def _has_errors(diagnostics: list[Diagnostic]) -> bool:
    return any(d.is_error for d in diagnostics)


# --------------------------------------------------------------- commands
def cmd_check(args) -> int:
    from spdl.lang import render

    diagnostics: list[Diagnostic] = []
    sources: dict[str, str] = {}
    for arg in _stdin_once(args.files):
        source = read_source(arg)
        if source.text is None:
            diagnostics += source.diagnostics
            continue
        compilation, found = _compile(source)
        sources.update(found)
        diagnostics += compilation.diagnostics
    if args.format == "text":
        _print_diagnostics(args, diagnostics, sources)
    elif args.format == "json":
        sys.stdout.write(render.render_json(diagnostics))
    elif args.format == "sarif":
        sys.stdout.write(render.render_sarif(diagnostics))
    else:
        sys.stdout.write(render.render_github(diagnostics))
    return EXIT_ERRORS if _has_errors(diagnostics) else EXIT_OK


def _stdin_once(files: list[str]) -> list[str]:
    if files.count(STDIN) > 1:
        raise UsageError("`-` (standard input) can be given only once")
    return files


def _compiled_model(args):
    """Read and check ``args.file``: the model, or ``None`` after printing its errors."""
    loaded = _load_model(args, args.file)
    return None if loaded is None else loaded[0]


def _load_model(args, arg: str):
    """Read and check a model: ``(model, sources)``, or ``None`` after printing its errors
    (as JSON on stdout for a command run with ``--format json``, else as text on stderr)."""
    source = read_source(arg)
    if source.text is None:
        _report(args, source.diagnostics, {})
        return None
    compilation, sources = _compile(source)
    _report(args, compilation.diagnostics, sources)
    if not compilation.ok:
        return None
    return compilation.model, sources


def _report(args, diagnostics: list[Diagnostic], sources: dict[str, str]) -> None:
    """Diagnostics of a command: with ``--format json`` and errors among them, a JSON list on
    stdout (as ``check --format json``); otherwise text on stderr (warnings never spoil stdout)."""
    if getattr(args, "format", "text") == "json" and _has_errors(diagnostics):
        from spdl.lang.render import render_json

        sys.stdout.write(render_json(diagnostics))
        sys.stdout.flush()
    else:
        _print_diagnostics(args, diagnostics, sources)


def cmd_compile(args) -> int:
    from spdl import backends

    options = _parse_options(args.option or [])
    if args.duration is not None:
        options["duration"] = args.duration
    try:
        backend = backends.get(args.target)
    except backends.UnknownBackendError as error:
        for failure in backends.load_errors():
            _message(f"warning: {failure}")
        _error(str(error))
        return EXIT_USAGE
    to_file = args.output not in (None, STDIN)
    check_output = getattr(backend, "check_output", None)
    if to_file and callable(check_output):
        try:
            check_output(args.output)
        except backends.OptionError as error:
            _error(str(error))
            return EXIT_USAGE
    loaded = _load_model(args, args.file)
    if loaded is None:
        return EXIT_ERRORS
    model, sources = loaded
    try:
        result = backend.compile(model, options)
    except backends.OptionError as error:
        _error(str(error))
        return EXIT_USAGE
    except backends.BackendError as error:
        _error(f"target `{backend.name}`: {error}")
        return EXIT_ERRORS
    except SpdlError as error:  # e.g. cpsat: a job no available robot can staff
        _report(args, error.diagnostics, sources)
        return EXIT_ERRORS
    summary = getattr(backend, "summary", None)
    if not to_file:
        if callable(summary) and args.output is None:
            _print_summary(args, backend, summary(result), None)
            return EXIT_OK
        backend.write(result, sys.stdout)
        sys.stdout.flush()
        return EXIT_OK
    try:
        backend.write(result, args.output)
    except OSError as error:
        raise CommandFailed(f"cannot write {args.output}: {_reason(error)}") from None
    if callable(summary):
        _print_summary(args, backend, summary(result), args.output)
    return EXIT_OK


def _print_summary(args, backend, data: dict, written: str | None) -> None:
    """A backend's summary of what it compiled: a small table, or JSON with ``--format json``."""
    if written is not None:
        data = {**data, "output": written}
    if args.format == "json":
        sys.stdout.write(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
        return
    unit = data.get("time_unit") or ""
    rows: list[tuple[str, str]] = []
    for key in ("variables", "constraints", "jobs", "robots"):
        if data.get(key) is not None:
            rows.append((key, str(data[key])))
    tick = data.get("tick")
    if data.get("horizon") is not None:
        horizon = f"{data['horizon']} ticks"
        if tick is not None:
            horizon += f" = {_num(data['horizon'] * tick)} {unit}".rstrip()
        rows.append(("horizon", horizon))
    if tick is not None:
        rows.append(("tick", f"{_num(tick)} {unit}".rstrip()))
    if data.get("duration"):
        rows.append(("durations", f"{data['duration']} of each distribution"))
    if data.get("rounding") is not None:
        rows.append(("rounding", _rounding_text(data["rounding"], tick, unit)))
    if data.get("objective"):
        criteria = list(data["objective"])
        text = criteria[0] + (f" (then {', '.join(criteria[1:])} when solving)" if len(criteria) > 1 else "")
        rows.append(("objective", f"minimise {text}"))
    if data.get("warm_start") is not None:
        rows.append(("warm start", f"makespan {_num(data['warm_start'])} {unit}".rstrip()))
    if written is not None:
        kind = "text" if written.lower().endswith("txt") else "binary"
        rows.append(("written", f"{written} ({kind})"))
    title = f"{backend.name} model" + (f" of {data['model']}" if data.get("model") else "")
    _print_table(args, title, ("", ""), rows, header=False)


def _rounding_text(rounding: float, tick: float | None, unit: str) -> str:
    step = f"{_num(tick)} {unit}".rstrip() if tick is not None else "one tick"
    if rounding <= 1e-9:
        return f"none: every duration is a whole number of {step} ticks"
    return f"durations rounded to ticks of {step}, by at most {_num(rounding, 3)} {unit}".rstrip()


def _num(value: float | None, digits: int = 6) -> str:
    """A number for people: ``43``, ``12.5``, ``0.306``; ``-`` for none."""
    if value is None:
        return "-"
    rounded = round(float(value), digits)
    if rounded == int(rounded) and abs(rounded) < 1e15:
        return str(int(rounded))
    return f"{rounded:.{digits}f}".rstrip("0").rstrip(".")


def _console(args, stream: TextIO | None = None):
    from rich.console import Console

    from spdl.lang.render import console_for

    stream = stream or sys.stdout
    console = console_for(stream, _color(args))
    if not console.is_terminal:  # a file or a pipe: no colour, and no wrapping at 80 columns
        console = Console(file=stream, highlight=False, soft_wrap=False, markup=False, emoji=False,
                          no_color=True, color_system=None, width=max(console.width, 200))
    return console


def _print_table(args, title: str | None, columns: Sequence[str], rows: Sequence[Sequence[str]],
                 *, header: bool = True, justify: Sequence[str] = ()) -> None:
    """A small rich table on stdout (plain text without trailing blanks when it is not a terminal)."""
    from rich import box
    from rich.table import Table

    table = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD if header else None, show_header=header,
                  show_edge=False, pad_edge=False, title_style="bold")
    for i, column in enumerate(columns):
        table.add_column(column, justify=justify[i] if i < len(justify) else "left",  # type: ignore[arg-type]
                         style="bold" if not header and i == 0 else None)
    for row in rows:
        table.add_row(*row)
    console = _console(args)
    if console.is_terminal:
        console.print(table)
    else:
        with console.capture() as capture:
            console.print(table)
        sys.stdout.write("".join(line.rstrip() + "\n" for line in capture.get().splitlines()))
    sys.stdout.flush()


def _parse_options(pairs: list[str]) -> dict[str, str]:
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"an option is KEY=VALUE, not `{pair}`")
        options[key.strip()] = value
    return options


def cmd_schema(args) -> int:
    from spdl.ir import Model

    Output(args.output).write_text(json.dumps(Model.model_json_schema(), indent=2, ensure_ascii=False))
    return EXIT_OK


def cmd_graph(args) -> int:
    from spdl.lang.graph import to_dot

    model = _compiled_model(args)
    if model is None:
        return EXIT_ERRORS
    Output(args.output).write_text(to_dot(model))
    return EXIT_OK


def cmd_fmt(args) -> int:
    try:
        from spdl.lang.format import format_source
    except ModuleNotFoundError as error:
        if error.name not in ("spdl.lang.format",):
            raise
        _error("`spdl fmt` is not available: this installation has no formatter (spdl.lang.format)")
        return EXIT_USAGE

    files = _stdin_once(args.files)
    failed = changed = unchanged = 0
    diagnostics: list[Diagnostic] = []
    sources: dict[str, str] = {}
    for arg in files:
        source = read_source(arg)
        if source.text is None:
            diagnostics += source.diagnostics
            failed += 1
            continue
        try:
            formatted = format_source(source.text, source.name)
        except SpdlError as error:
            diagnostics += error.diagnostics
            sources[source.name] = sources[os.path.normpath(source.name)] = source.text
            failed += 1
            continue
        differs = formatted != source.text
        if arg == STDIN:
            if args.check:
                if differs:
                    print(f"would reformat {STDIN_NAME}")
            else:
                sys.stdout.write(formatted)
                sys.stdout.flush()
        elif differs and args.check:
            print(f"would reformat {arg}")
        elif differs:
            try:
                with open(arg, "w", encoding="utf-8", newline="") as handle:
                    handle.write(formatted)
            except OSError as error:
                _error(f"cannot write {arg}: {_reason(error)}")
                failed += 1
                continue
            print(f"reformatted {arg}")
        changed += differs
        unchanged += not differs
    _print_diagnostics(args, diagnostics, sources)
    if not (len(files) == 1 and files[0] == STDIN and not args.check):
        _message(_fmt_summary(changed, unchanged, failed, args.check))
    if failed or (args.check and changed):
        return EXIT_ERRORS
    return EXIT_OK


def _fmt_summary(changed: int, unchanged: int, failed: int, check: bool) -> str:
    def files(n: int) -> str:
        return f"{n} file{'s' if n != 1 else ''}"

    parts = []
    if changed:
        parts.append(f"{files(changed)} {'would be reformatted' if check else 'reformatted'}")
    if unchanged:
        parts.append(f"{files(unchanged)} {'already formatted' if check else 'left unchanged'}")
    if failed:
        parts.append(f"{files(failed)} could not be formatted")
    return ", ".join(parts) or "no files"


# ---------------------------------------------------------- solve, verify
METHODS = ("cpsat", "greedy", "ect", "random")
GANTT_SUFFIXES = (".png", ".svg")
#: diagnostics listed per invalid JSON file (the rest are counted)
MAX_FIELD_ERRORS = 10


def _duration_arg(text: str) -> str:
    from spdl.backends.cpsat_target import check_duration

    try:
        return check_duration(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _objective_arg(text: str) -> list[str]:
    from spdl.backends.cpsat_target import check_objective

    try:
        return check_objective(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _positive(text: str, not_a_number: str, not_positive: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{not_a_number}, not `{text}`") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"{not_positive}, not `{text}`")
    return value


def positive_arg(text: str) -> float:
    """A positive finite number."""
    return _positive(text, "expected a number", "expected a positive number")


def _seconds_arg(text: str) -> float:
    return _positive(text, "the time limit is a number of seconds", "the time limit must be positive")


def count_arg(text: str) -> int:
    """A whole number of at least 1 (``2_000_000`` and ``2,000,000`` are fine)."""
    try:
        value = int(text.replace("_", "").replace(",", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, not `{text}`") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1, not `{text}`")
    return value


def _seed_arg(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"the seed is a whole number, not `{text}`") from None


def _read_json_model(arg: str, cls, code: str, what: str):
    """Read a JSON file into the pydantic model ``cls``: ``(value, [], sources)``, or
    ``(None, diagnostics, sources)`` with one ``code`` diagnostic saying what is wrong."""
    from pydantic import ValidationError

    source = read_source(arg)
    if source.text is None:
        reason = source.diagnostics[0].message if source.diagnostics else ""
        for prefix in ("file not found: ", f"cannot read {source.name}: "):
            if reason.startswith(prefix):
                reason = "file not found" if prefix.startswith("file") else reason[len(prefix):]
        return None, [Diagnostic(code, f"cannot read {what} {source.name}: {reason or 'unknown error'}")], {}
    sources = {source.name: source.text}
    try:
        data = json.loads(source.text)
    except json.JSONDecodeError as error:
        span = Span(source.name, error.lineno, error.colno, error.lineno, error.colno + 1)
        return None, [Diagnostic(code, f"{what} {source.name} is not valid JSON: {error.msg}", span)], sources
    except RecursionError:
        return None, [Diagnostic(code, f"{what} {source.name} is nested too deeply")], sources
    try:
        return cls.model_validate(data), [], sources
    except ValidationError as error:
        return None, [_validation_diagnostic(error, source.name, code, what)], sources


def _validation_diagnostic(error, name: str, code: str, what: str) -> Diagnostic:
    """A pydantic ValidationError as one readable diagnostic: a note per wrong field."""
    problems = error.errors(include_url=False)
    notes = []
    for problem in problems[:MAX_FIELD_ERRORS]:
        where = _json_path(problem.get("loc", ()))
        message = problem.get("msg", "invalid")
        if problem.get("type") == "extra_forbidden":
            message = "unknown field"
        elif problem.get("type") != "missing" and "input" in problem:
            shown = json.dumps(problem["input"], ensure_ascii=False, default=str)
            message += f" (found {shown if len(shown) <= 40 else shown[:37] + '...'})"
        notes.append(f"{where}: {message}")
    if len(problems) > MAX_FIELD_ERRORS:
        notes.append(f"... and {len(problems) - MAX_FIELD_ERRORS} more")
    count = f"{len(problems)} problem{'s' if len(problems) != 1 else ''}"
    return Diagnostic(code, f"{what} {name} is invalid ({count})", notes=notes,
                      help="the format is documented in docs/backends/cpsat.md")


def _json_path(loc: Sequence) -> str:
    path = ""
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    return path or "the file"


def _check_schedule_fields(schedule, name: str) -> list[Diagnostic]:
    """What pydantic cannot say: a usable tick and duration statistic."""
    import math
    import re

    problems = []
    if not (math.isfinite(schedule.tick) and schedule.tick > 0):
        problems.append(f"tick: must be a positive number (found {schedule.tick:g})")
    if not re.fullmatch(r"mean|p(\d{1,2}(\.\d+)?)", schedule.duration) or schedule.duration == "p0":
        problems.append(f"duration: must be `mean` or a percentile such as `p90` (found {json.dumps(schedule.duration)})")
    for i, job in enumerate(schedule.jobs):
        if not (math.isfinite(job.start) and math.isfinite(job.end)):
            problems.append(f"jobs[{i}]: start and end must be finite numbers")
    if not problems:
        return []
    return [Diagnostic("E702", f"schedule {name} is invalid ({len(problems)} problem{'s' * (len(problems) != 1)})",
                       notes=problems, help="the format is documented in docs/backends/cpsat.md")]


def _load_with_state(args):
    """``args.file`` loaded and ``--state`` applied: ``(model, sources, snapshot)``, or ``None`` after reporting."""
    loaded = _load_model(args, args.file)
    if loaded is None:
        return None
    model, sources = loaded
    replanned = _with_state(args, model, sources)
    if replanned is None:
        return None
    return replanned[0], sources, replanned[1]


def _with_state(args, model, sources: dict[str, str]):
    """The model after ``--state SNAPSHOT.json`` (if given), or ``None`` after printing why not."""
    if not getattr(args, "state", None):
        return model, None
    from spdl.semantics.snapshot import Snapshot, apply_snapshot

    snapshot, diagnostics, found = _read_json_model(args.state, Snapshot, "E701", "snapshot")
    if snapshot is None:
        _report(args, diagnostics, found)
        return None
    try:
        return apply_snapshot(model, snapshot), snapshot
    except SpdlError as error:
        for d in error.diagnostics:
            if d.span is None:
                d.notes.append(f"in the snapshot {args.state}")
        _report(args, error.diagnostics, {**sources, **found})
        return None


def cmd_solve(args) -> int:
    if args.gantt is not None:
        _check_gantt(args.gantt)
    loaded = _load_with_state(args)
    if loaded is None:
        return EXIT_ERRORS
    model, sources, snapshot = loaded
    try:
        schedule = _run_method(args, model)
    except SpdlError as error:  # infeasible, or no schedule within the limit: say why, with the source
        _report(args, error.diagnostics, sources)
        return EXIT_ERRORS
    if snapshot is not None and not schedule.time:
        schedule = schedule.model_copy(update={"time": snapshot.time})

    from spdl.scheduling.verify import verify

    violations = verify(model, schedule)
    if violations and args.method != "cpsat" and all(v.rule == "deadline" for v in violations):
        # the dispatchers do not plan for deadlines: missing one is a limit of the heuristic, not a bug
        _report(args, [Diagnostic("E601", f"the {args.method} schedule misses a deadline: {v.message}",
                                  model.span_of("job", v.jobs[0], "deadline") or model.span_of("job", v.jobs[0]),
                                  help="the dispatchers ignore deadlines; try --method cpsat")
                       for v in violations], sources)
        return EXIT_ERRORS
    if violations:
        _message(f"internal error: the {schedule.method or args.method} schedule fails verification (please report this):")
        for v in violations:
            _message(f"  {v}")
        return EXIT_INTERNAL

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


def _run_method(args, model):
    from spdl.semantics.timing import Timing

    if args.method == "cpsat":
        from spdl.backends import cpsat

        progress = None
        if args.format == "text":
            started = time.perf_counter()
            criterion = (args.objective or list(model.objective) or ["makespan"])[0]

            def progress(seconds: float, value: float) -> None:
                _message(f"{time.perf_counter() - started:7.2f} s  {criterion} {_num(value)}")
                _stderr().flush()

        options = cpsat.Options(time_limit=args.time_limit, workers=args.workers, seed=args.seed,
                                duration=args.duration, objective=args.objective, on_solution=progress)
        return cpsat.solve(model, options)

    from spdl.scheduling.dispatch import DispatchError, dispatch

    try:
        return dispatch(model, args.method, timing=Timing(model, args.duration), seed=args.seed)
    except DispatchError as error:
        raise SpdlError([Diagnostic("E604", f"the {args.method} dispatcher found no schedule: {error}",
                                    help="try --method cpsat, which also explains why a model is infeasible")]) from None


def _print_schedule(args, model, schedule) -> None:
    from spdl.semantics.timing import Timing

    unit = model.units.time
    rows = []
    for job in sorted(schedule.jobs, key=lambda j: (j.start, j.end, j.job)):
        robots = ", ".join(f"{op}={robot}" for op, robot in job.robots.items())
        rows.append((job.job, job.plan, robots, _num(job.start), _num(job.end)))
    title = f"schedule of {model.name}" if model.name else "schedule"
    if rows:
        _print_table(args, title, ("job", "plan", "robots", "start", "end"), rows, justify=("left",) * 3 + ("right",) * 2)
    else:
        _console(args).print(f"{title}: nothing left to do")
    print()
    criteria = args.objective or list(model.objective) or ["makespan"]
    facts = [("makespan", f"{_num(schedule.makespan)} {unit}"), ("status", schedule.status)]
    if schedule.objective is not None:
        criterion = criteria[0] if schedule.method == "cpsat" else "makespan"
        facts.append(("objective", f"{_num(schedule.objective)} ({criterion})"))
    if schedule.lower_bound is not None:
        facts.append(("lower bound", _num(schedule.lower_bound)))
    if schedule.gap is not None:
        facts.append(("gap", f"{schedule.gap * 100:.1f} %"))
    facts.append(("method", schedule.method or args.method))
    if schedule.duration != "mean":
        facts.append(("durations", f"{schedule.duration} of each distribution"))
    if schedule.time:
        facts.append(("from", f"{_num(schedule.time)} {unit} (the snapshot's time)"))
    rounding = Timing(model, schedule.duration, schedule.tick).rounding
    if rounding > 1e-9:
        facts.append(("note", _rounding_text(rounding, schedule.tick, unit)))
    _print_table(args, None, ("", ""), facts, header=False)


def _check_gantt(path: str) -> None:
    import importlib.util
    from pathlib import Path

    if Path(path).suffix.lower() not in GANTT_SUFFIXES:
        raise UsageError(f"--gantt writes a .png or .svg file, not `{Path(path).suffix or path}`")
    if importlib.util.find_spec("matplotlib") is None:
        raise CommandFailed("the Gantt chart needs matplotlib: pip install 'spdl[plot]'")


def _write_gantt(model, schedule, path: str) -> None:
    from spdl.scheduling.gantt import plot_gantt

    try:
        plot_gantt(model, schedule, path)
    except RuntimeError as error:  # matplotlib is missing
        raise CommandFailed(str(error)) from None
    except ValueError as error:
        raise UsageError(str(error)) from None
    except OSError as error:
        raise CommandFailed(f"cannot write {path}: {_reason(error)}") from None


def cmd_verify(args) -> int:
    from spdl.scheduling.schedule import Schedule
    from spdl.scheduling.verify import verify

    loaded = _load_with_state(args)
    if loaded is None:
        return EXIT_ERRORS
    model, sources, _ = loaded
    schedule, diagnostics, found = _read_json_model(args.schedule, Schedule, "E702", "schedule")
    if schedule is not None:
        diagnostics = _check_schedule_fields(schedule, args.schedule)
    if diagnostics:
        _report(args, diagnostics, found)
        return EXIT_ERRORS
    violations = verify(model, schedule)
    if args.format == "json":
        sys.stdout.write(json.dumps({"valid": not violations, "violations": [v.to_dict() for v in violations]},
                                    indent=2, ensure_ascii=False) + "\n")
        return EXIT_ERRORS if violations else EXIT_OK
    unit = model.units.time
    if not violations:
        jobs = len(schedule.jobs)
        print(f"valid: {jobs} job{'s' if jobs != 1 else ''}, makespan {_num(schedule.makespan)} {unit}")
        return EXIT_OK
    for v in violations:
        print(f"invalid [{v.rule}] {v.message}")
        details = []
        if v.jobs:
            details.append("jobs: " + ", ".join(v.jobs))
        if v.robots:
            details.append("robots: " + ", ".join(v.robots))
        if v.times:
            details.append("times: " + ", ".join(f"{_num(t)} {unit}" for t in v.times))
        if details:
            print("    " + "; ".join(details))
    print(f"{len(violations)} violation{'s' if len(violations) != 1 else ''}")
    return EXIT_ERRORS


# ------------------------------------------------------------------- simulate
def cmd_simulate(args) -> int:
    from spdl.gym.simulate import run_cli  # Gymnasium is imported only for this command

    return run_cli(args)


# ------------------------------------------------------------------- import
def cmd_import(args) -> int:
    from pathlib import Path

    from spdl.lang.importers import import_fjsp, import_jsp

    source = read_source(args.file)
    if source.text is None:
        _print_diagnostics(args, source.diagnostics, {})
        return EXIT_ERRORS
    name = args.name or (Path(source.name).stem if args.file != STDIN else args.kind)
    importer = import_jsp if args.kind == "jsp" else import_fjsp
    try:
        text = importer(source.text, name, source.name)
    except SpdlError as error:
        sources = {source.name: source.text, os.path.normpath(source.name): source.text}
        _print_diagnostics(args, error.diagnostics, sources)
        return EXIT_ERRORS
    Output(args.output).write_text(text)
    return EXIT_OK


# ----------------------------------------------------------------- parser
# ------------------------------------------------------------------- mdp
def cmd_mdp(args) -> int:
    from spdl.mdp.cli import run  # numpy and scipy are imported only for this command

    return run(args)


# ------------------------------------------------------------------- lsp
def cmd_lsp(args) -> int:
    try:
        from spdl.lsp.server import main as serve
    except ImportError as error:
        raise UsageError(f"the language server needs pygls and lsprotocol ({error}); "
                         "install them with: pip install 'spdl[lsp]'") from None
    return serve()


class _Parser(argparse.ArgumentParser):
    """Usage errors say which subcommand's ``--help`` to read."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n(see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="spdl",
        description="Check, format, compile and schedule .spd models of multi-robot assembly problems.",
        epilog="exit codes: 0 ok, 1 errors in the input, 2 usage error, 3 internal error. "
               "Run `spdl COMMAND --help` for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"spdl {__version__}")
    parser.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                        help="colour diagnostics: auto (only on a terminal, default), always, never")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--color", choices=("auto", "always", "never"), default=argparse.SUPPRESS,
                        help="colour diagnostics: auto (only on a terminal, default), always, never")

    def command(name: str, func: Callable[[argparse.Namespace], int], help: str, description: str):
        p = sub.add_parser(name, help=help, description=description, parents=[common])
        p.set_defaults(func=func)
        return p

    p = command("check", cmd_check, "check models and report diagnostics",
                "Check .spd files (`-`: standard input) and report every diagnostic. "
                "Exit 0 if there are no errors (warnings allowed), 1 if there are.")
    p.add_argument("files", nargs="+", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("--format", choices=FORMATS, default="text",
                   help="text (for people, on stderr; default), or on stdout: json (a list of diagnostics), "
                        "sarif (SARIF 2.1.0), github (GitHub Actions annotations)")

    p = command("fmt", cmd_fmt, "format models in place",
                "Format .spd files in place (only files that change are written). "
                "`-` formats standard input to standard output.")
    p.add_argument("files", nargs="+", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("--check", action="store_true",
                   help="change nothing; list the files that would be reformatted and exit 1 if there are any")

    p = command("compile", cmd_compile, "compile a model to a target",
                "Check a model and, if it has no errors, compile it to a target. "
                "An unknown or unavailable target exits with 2.")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-t", "--target", default="json", metavar="NAME",
                   help="the backend to compile to (default: json; built in: json, cpsat, gym, mdp; "
                        "more can be installed as `spdl.backends` plugins)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="write here instead of standard output (cpsat: model.pb binary or model.pbtxt text)")
    p.add_argument("-O", "--option", action="append", metavar="KEY=VALUE",
                   help="an option for the backend (repeatable), e.g. -O indent=4 for json, "
                        "-O objective=makespan,travel for cpsat")
    p.add_argument("--duration", type=_duration_arg, metavar="STAT",
                   help="the duration statistic of integer targets (cpsat): mean or p1..p99, e.g. p90")
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="how targets with a summary (cpsat) print it: a table (default) or JSON")

    p = command("schema", cmd_schema, "print the JSON schema of the json target",
                "Print the JSON schema of the IR, i.e. of `spdl compile --target json` output.")
    p.add_argument("-o", "--output", metavar="OUT", help="write here instead of standard output")

    p = command("graph", cmd_graph, "draw the precedence graph (Graphviz DOT)",
                "Print the precedence graph of a model as Graphviz DOT: one node per job, "
                "continuity arcs in bold blue. Render it with e.g. `dot -Tsvg`.")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-o", "--output", metavar="OUT.dot", help="write here instead of standard output")

    p = command("solve", cmd_solve, "schedule a model (CP-SAT or a dispatcher)",
                "Check a model and schedule it: with CP-SAT (default; improving solutions are shown as they "
                "are found) or a dispatching heuristic. Every schedule is verified before it is printed. "
                "Exit 0 with a schedule, 1 when the model has errors or is infeasible (the diagnostics say why).")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-m", "--method", choices=METHODS, default="cpsat",
                   help="cpsat (optimise, default), or a dispatcher: greedy, ect (earliest completion), random")
    p.add_argument("--time-limit", type=_seconds_arg, default=10.0, metavar="S",
                   help="seconds CP-SAT may take in all (default 10)")
    p.add_argument("--workers", type=count_arg, default=2, metavar="N", help="CP-SAT search workers (default 2)")
    p.add_argument("--seed", type=_seed_arg, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--duration", type=_duration_arg, default="mean", metavar="STAT",
                   help="which statistic of each duration distribution to schedule with: mean (default) or "
                        "a percentile p1..p99, e.g. p90")
    p.add_argument("--objective", type=_objective_arg, metavar="CRITERIA",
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

    p = command("simulate", cmd_simulate, "run policies in the Gymnasium environment",
                "Run policies episode after episode in the environment of a model (spdl/Assembly-v0; "
                "a new project per episode when the model has a scenario) and print makespan statistics. "
                "cpsat solves each project offline (full knowledge) and replays the schedule. See docs/backends/gym.md.")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-p", "--policy", action="append", metavar="NAME",
                   help="random, greedy, ect, cpsat or mdp (the exact MDP's optimal policy); "
                        "repeat or comma-separate (default: random,greedy,ect)")
    p.add_argument("-n", "--episodes", type=count_arg, default=100, metavar="N", help="episodes per policy (default 100)")
    p.add_argument("--seed", type=_seed_arg, default=0, metavar="S", help="episode e is reset with seed S + e (default 0)")
    p.add_argument("--query", choices=("step", "event"), default="event",
                   help="ask the policy every tick (step) or only when a decision exists (event, default)")
    p.add_argument("--jobs", choices=("auto", "model", "scenario"), default="auto",
                   help="the model's jobs or projects sampled from its scenario (default auto: the scenario if no jobs)")
    p.add_argument("--scenario", metavar="NAME", help="which scenario to sample (default: the first)")
    p.add_argument("--durations", default="sample", metavar="STAT",
                   help="sample (stochastic, default), or a statistic: mean or p1..p99 (deterministic)")
    p.add_argument("--time-limit", type=_seconds_arg, default=10.0, metavar="S",
                   help="seconds per CP-SAT solve for --policy cpsat (default 10)")
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="text (a table, default) or json (statistics and every makespan)")

    from spdl.mdp import cli as mdp_cli  # a light module: argparse only

    mdp_cli.add_arguments(command("mdp", cmd_mdp, "the exact MDP: minimum expected makespan, optimal policy",
                                  mdp_cli.DESCRIPTION))

    p = command("lsp", cmd_lsp, "run the language server (for editors)",
                "Run the spdl language server over standard input and output (LSP), for editors: "
                "diagnostics, hover, definition, references, completion, outline, formatting and rename. "
                "Needs the `lsp` extra: pip install 'spdl[lsp]'. See docs/editors.md.")
    p.add_argument("--stdio", action="store_true", help="accepted for clients that pass it; stdio is the only transport")
    return parser


# ------------------------------------------------------------------- main
def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (the console script exits with it)."""
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_ERRORS


def _main(argv: list[str]) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit:  # --help, --version, usage errors
        return exit.code if isinstance(exit.code, int) else (EXIT_OK if exit.code is None else EXIT_USAGE)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    _tolerant_streams()
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except (KeyboardInterrupt, BrokenPipeError):
        raise
    except UsageError as error:
        _error(str(error))
        return EXIT_USAGE
    except CommandFailed as error:
        _error(str(error))
        return EXIT_ERRORS
    except SpdlError as error:  # an API call refused its input: show what it found
        _print_diagnostics(args, error.diagnostics, {})
        return EXIT_ERRORS
    except RecursionError:
        _message("internal error: RecursionError: the input is nested too deeply (please report this)")
        return EXIT_INTERNAL
    except Exception as error:
        _message(f"internal error: {type(error).__name__}: {error} (please report this)")
        return EXIT_INTERNAL


def _tolerant_streams() -> None:
    """Never crash on a character the terminal's encoding cannot show."""
    for stream in (sys.stdout, sys.stderr):
        if stream is sys.__stdout__ or stream is sys.__stderr__:
            with contextlib.suppress(AttributeError, ValueError, OSError):
                stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]


def _silence_stdout() -> None:
    """After a broken pipe (``spdl schema | head``), keep Python from complaining at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
