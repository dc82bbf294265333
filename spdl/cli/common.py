"""What every command shares: reading sources, exit codes, errors, loading a model (with
``--state``), reporting diagnostics, tables, output paths, and one set of argument validators."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from spdl.diagnostics import Diagnostic, SpdlError
from spdl.execution import MAX_EPISODES as _MAX_EPISODES
from spdl.lang.sources import INPUT_CODE, SourceError, input_problem, read_source_file, read_source_stream

STDIN = "-"
STDIN_NAME = "<stdin>"

EXIT_OK = 0
EXIT_ERRORS = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """Reported as ``error: <message>`` with exit code 2."""


class CommandFailed(Exception):
    """Reported as ``error: <message>`` with exit code 1."""


class StdoutFailed(CommandFailed):
    """Standard output could not be written (``> /dev/full``, a full disk): exit 1, and stdout is
    then silenced so that Python's own flush at exit does not fail again."""


# ------------------------------------------------------------------ input
@dataclass
class Source:
    """One input: its name in diagnostics and its text (``None`` when it could not be read)."""

    arg: str
    name: str
    text: str | None
    diagnostics: list[Diagnostic] = field(default_factory=list)




def read_source(arg: str) -> Source:
    """Read a path, or stdin for ``-``; a failure becomes an E505 diagnostic (E504 for what is not a
    regular file, E005 for one over the size limit)."""
    if arg == STDIN:
        if sys.stdin is None:
            return Source(arg, STDIN_NAME, None, [Diagnostic(INPUT_CODE, f"cannot read {STDIN_NAME}: "
                                                                         "there is no standard input")])
        if hasattr(sys.stdin, "buffer"):  # at most the source size limit, like a file
            try:
                return Source(arg, STDIN_NAME, read_source_stream(sys.stdin.buffer, STDIN_NAME))
            except SourceError as refused:
                return Source(arg, STDIN_NAME, None, [input_problem(refused, STDIN_NAME)])
        try:
            data = sys.stdin.read()
        except OSError as error:
            return Source(arg, STDIN_NAME, None, [Diagnostic(INPUT_CODE, f"cannot read {STDIN_NAME}: {reason(error)}")])
        return _decode(arg, STDIN_NAME, data)
    try:  # regular files only (not /dev/zero, a FIFO), at most the source size limit
        return Source(arg, arg, read_source_file(arg))
    except SourceError as refused:
        return Source(arg, arg, None, [input_problem(refused, arg)])
    except SpdlError as refused:
        return Source(arg, arg, None, refused.diagnostics)


def _decode(arg: str, name: str, data: bytes | str) -> Source:
    if isinstance(data, str):
        return Source(arg, name, data.removeprefix("\ufeff"))
    try:
        return Source(arg, name, data.decode("utf-8-sig"))
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        return Source(arg, name, None, [Diagnostic(INPUT_CODE, f"cannot read {name}: it is not UTF-8 text "
                                                           f"(invalid byte on line {line})")])


def reason(error: OSError) -> str:
    """An OS error for people."""
    if isinstance(error, IsADirectoryError):
        return "it is a directory"
    if isinstance(error, PermissionError):
        return "permission denied"
    return error.strerror or str(error)


def stdin_once(files: list[str]) -> list[str]:
    if files.count(STDIN) > 1:
        raise UsageError("`-` (standard input) can be given only once")
    return files


def sources_of(compilation, source: Source) -> dict[str, str]:
    """Every file's text by the name diagnostics use (the root and its includes)."""
    sources = {source.name: source.text or ""}
    if not source.name.startswith("<"):
        sources[os.path.normpath(source.name)] = source.text or ""
    for path, file in compilation.expanded.files.items():
        if getattr(file, "source", None):
            sources.setdefault(path, file.source)
    return sources


def compile_text(source: Source, params: dict[str, str] | None = None, include_path: list[str] | None = None):
    """The front end on one source (with ``-D`` parameter overrides and ``--include-path`` folders):
    ``(compilation, sources)``."""
    from spdl import api
    from spdl.lang.expand import override_file, override_source

    compilation = api.compile_source(source.text or "", source.name, params=params, include_path=include_path)
    sources = sources_of(compilation, source)
    for name, value in (params or {}).items():
        sources[override_file(name)] = override_source(name, value)
    return compilation, sources


def defines(args) -> dict[str, str] | None:
    """``-D NAME=VALUE`` options as a mapping (the last of a name wins); a malformed one is a usage error."""
    given = getattr(args, "define", None)
    if not given:
        return None
    out: dict[str, str] = {}
    for text in given:
        name, sep, value = text.partition("=")
        if not sep or not name.strip().isidentifier() or not value.strip():
            raise UsageError(f"-D takes NAME=VALUE (a parameter of the model and an .spd value), not `{text}`")
        out[name.strip()] = value.strip()
    return out


# ----------------------------------------------------------------- models
def load_model(args, arg: str):
    """Read and check a model: ``(model, sources)``, or ``None`` after printing its errors
    (as JSON on stdout for a command run with ``--format json``, else as text on stderr)."""
    source = read_source(arg)
    if source.text is None:
        report(args, source.diagnostics, {})
        return None
    compilation, sources = compile_text(source, defines(args), getattr(args, "include_path", None))
    report(args, compilation.diagnostics, sources)
    if not compilation.ok:
        return None
    for included in list(compilation.expanded.files)[1:]:  # the root was checked before the work
        if not included.startswith("<"):
            refuse_replacing_inputs(outputs_of(args), {"include": included})
    return compilation.model, sources


#: the options that name a file a command writes (by their ``args`` names)
OUTPUT_OPTIONS = {"output": "-o", "gantt": "--gantt", "map": "--map", "log": "--log", "plot": "--plot"}


def outputs_of(args) -> dict[str, str | None]:
    """The files the command was asked to write, by option (for :func:`refuse_replacing_inputs`)."""
    return {option: getattr(args, dest, None) for dest, option in OUTPUT_OPTIONS.items()}


def compiled_model(args):
    """Read and check ``args.file``: the model, or ``None`` after printing its errors."""
    loaded = load_model(args, args.file)
    return None if loaded is None else loaded[0]


def read_json(args, arg: str, sources: dict[str, str], code: str, what: str, parse):
    """The JSON file ``arg`` parsed by ``parse(text, name)`` (an API function raising SpdlError):
    ``(value, sources with its text)``; raises :class:`Reported` after printing why not."""
    source = read_source(arg)
    if source.text is None:
        text = source.diagnostics[0].message if source.diagnostics else "unknown error"
        text = text.replace(f"input file not found: {source.name}", "file not found").removeprefix(f"cannot read {source.name}: ")
        report(args, [Diagnostic(code, f"cannot read {what} {source.name}: {text}")], sources)
        raise Reported
    found = {**sources, source.name: source.text}
    try:
        return parse(source.text, source.name), found
    except SpdlError as failure:
        report(args, failure.diagnostics, found)
        raise Reported from None


class Reported(Exception):
    """The problem was printed already: the command exits 1."""


def with_state(args, model, sources: dict[str, str]):
    """The model after ``--state SNAPSHOT.json`` (if given): ``(model, snapshot)``, or ``None`` after printing why not."""
    if not getattr(args, "state", None):
        return model, None
    from spdl import api

    try:
        snapshot, found = read_json(args, args.state, sources, "E701", "snapshot", api.parse_snapshot)
    except Reported:
        return None
    try:
        return api.apply_state(model, snapshot)
    except SpdlError as failure:
        for d in failure.diagnostics:
            if d.span is None:
                d.notes.append(f"in the snapshot {args.state}")
        report(args, failure.diagnostics, found)
        return None


def load_with_state(args):
    """``args.file`` loaded and ``--state`` applied: ``(model, sources, snapshot)``, or ``None`` after reporting."""
    loaded = load_model(args, args.file)
    if loaded is None:
        return None
    model, sources = loaded
    replanned = with_state(args, model, sources)
    if replanned is None:
        return None
    return replanned[0], sources, replanned[1]


# ----------------------------------------------------------------- output
class Output:
    """Where a command's result goes: a file (``-o``, written atomically) or stdout."""

    def __init__(self, path: str | None):
        self.path = None if path in (None, STDIN) else path

    def write_text(self, text: str) -> None:
        if not text.endswith("\n"):
            text += "\n"
        if self.path is None:
            sys.stdout.write(text)
            sys.stdout.flush()
            return
        write_file(self.path, text)


@dataclass
class Staged:
    """A write in progress: the command writes ``path`` (and any sibling files beside it, e.g. PRISM's
    ``.sta``, ``.lab``); they replace the files of the same names beside the target only when all went well."""

    path: str
    target: str
    #: the files put in place, by their final names (filled when the block ends without an error)
    written: list[str] = field(default_factory=list)


@contextlib.contextmanager
def atomic_output(path: str, *, replace: Iterable[str] | bool = True) -> Iterator[Staged]:
    """Write a user's file so that it is never lost: the block writes ``staged.path`` (same name, in a
    temporary folder beside the target, so on the same file system), every file it wrote is flushed to
    disk and then renamed over its target (``os.replace``: the old file or the new one, never half of
    either), keeping the old file's permission bits. On any failure the temporaries are removed, the old
    files are left as they were and a :class:`CommandFailed` (exit 1) says why. Devices and pipes
    (``/dev/null``, ``/dev/stdout``) are written directly. A symbolic link is followed (the link stays).

    ``replace``: which existing files beside the target the block may replace besides ``path`` itself
    (``True``: any; else their names): one it writes that already exists and is not among them is a
    :class:`UsageError` and nothing is replaced."""
    real = os.path.realpath(path)
    if os.path.exists(real) and not os.path.isfile(real):  # a device, a FIFO, a terminal
        staged = Staged(path, path)
        try:
            yield staged
        except BrokenPipeError:
            raise
        except OSError as failure:
            raise CommandFailed(f"cannot write {path}: {reason(failure)}") from None
        staged.written = [path]
        return
    folder = os.path.dirname(real) or "."
    try:
        temporary = tempfile.mkdtemp(prefix=".spdl-write-", dir=folder)
    except OSError as failure:
        raise CommandFailed(f"cannot write {path}: {reason(failure)}") from None
    staged = Staged(os.path.join(temporary, os.path.basename(real)), real)
    try:
        try:
            yield staged
            names = sorted(sorted(os.listdir(temporary)), key=lambda n: n == os.path.basename(real))  # named last
            allowed = None if replace is True else {os.path.basename(real)} | {os.path.basename(p) for p in replace or ()}
            clashes = [os.path.join(os.path.dirname(path), n) for n in names
                       if allowed is not None and n not in allowed and os.path.lexists(os.path.join(folder, n))]
            refuse_replacing_siblings(path, clashes)
            for name in names:
                written, destination = os.path.join(temporary, name), os.path.join(folder, name)
                _keep_mode(written, destination)
                _fsync(written)
            for name in names:
                os.replace(os.path.join(temporary, name), os.path.join(folder, name))
            _fsync(folder)
        except BrokenPipeError:
            raise
        except OSError as failure:
            raise CommandFailed(f"cannot write {path}: {reason(failure)}") from None
    finally:
        shutil.rmtree(temporary, ignore_errors=True)
    # as the user named them: beside the path given, unless that is a link to another folder
    base = os.path.dirname(path) if os.path.samefile(os.path.dirname(path) or ".", folder) else folder
    staged.written = [path if n == os.path.basename(real) else os.path.join(base, n)
                      for n in sorted(names, key=lambda n: n != os.path.basename(real))]


def _keep_mode(written: str, destination: str) -> None:
    """The permission bits of the file being replaced (a new file keeps the umask's)."""
    try:
        mode = stat.S_IMODE(os.stat(destination).st_mode)
    except OSError:
        return
    os.chmod(written, mode)


def _fsync(path: str) -> None:
    """Flush a file (or a folder's entries) to disk; a file system that cannot fsync a folder is let be."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:
        if not os.path.isdir(path):
            raise
    finally:
        os.close(fd)


def write_file(path: str, data: str | bytes) -> None:
    """``data`` to ``path`` atomically (:func:`atomic_output`): text as UTF-8, newlines as given."""
    with atomic_output(path) as staged:
        if isinstance(data, bytes):
            with open(staged.path, "wb") as handle:
                handle.write(data)
        else:
            with open(staged.path, "w", encoding="utf-8", newline="") as handle:
                handle.write(data)


def save_figure(figure, path: str, **options) -> None:
    """A matplotlib figure saved atomically (:func:`atomic_output`), in the format ``path``'s suffix names."""
    fmt = Path(path).suffix.lower().lstrip(".") or None
    with atomic_output(path) as staged:
        figure.savefig(staged.path, format=fmt, **options)


def same_file(a: str, b: str) -> bool:
    """Whether two paths name one file (symbolic links, ``./m.spd`` and ``m.spd``, hard links)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def refuse_replacing_siblings(path: str, siblings: Iterable[str], option: str = "--overwrite") -> None:
    """A usage error (exit 2, before any work) when files written beside ``path`` without being named
    (PRISM's ``.sta``, ``.lab``, ... beside ``-o x.tra``) exist already and ``option`` was not given."""
    existing = [s for s in siblings if os.path.lexists(s)]
    if existing:
        them = "it" if len(existing) == 1 else "them"
        raise UsageError(f"{path} comes with {', '.join(existing)}, which already exist{'s' if len(existing) == 1 else ''}: "
                         f"refusing to replace {them} ({option} replaces {them})")


def refuse_replacing_inputs(outputs: Mapping[str, str | None | Iterable[str]],
                            inputs: Mapping[str, str | None]) -> None:
    """A usage error (exit 2, before any work) when an output (``{option: path or paths}``) would
    replace an input (``{what: path}``, e.g. ``{"FILE": "m.spd", "--state": "s.json"}``) or another
    output; standard input and output (``-``) are never files."""
    given: list[tuple[str, str]] = []
    for option, paths in outputs.items():
        if paths is None:
            continue
        for p in ([paths] if isinstance(paths, str) else paths):
            if p != STDIN:
                given.append((option, p))
    read = [(what, p) for what, p in inputs.items() if p is not None and p != STDIN]
    for option, out in given:
        for what, arg in read:
            if os.path.exists(out) and same_file(out, arg):
                named = {"FILE": f"the input {arg}", "--state": f"the snapshot {arg} (--state)",
                         "include": f"the included file {arg}"}.get(what, f"{what} {arg}")
                raise UsageError(f"{option} {out} would replace {named}: write to another file")
    for i, (option, out) in enumerate(given):
        for other, second in given[i + 1:]:
            if same_file(out, second):
                raise UsageError(f"{option} {out} and {other} {second} are the same file: give two different files")


def check_output_path(path: str | None, suffixes: Sequence[str] = (), *, option: str = "-o",
                      what: str = "a") -> None:
    """Refuse, before any work, an output path that cannot be written: a wrong suffix (usage, exit 2),
    a missing or read-only directory, a directory given as the file (exit 1). Devices (``/dev/null``) pass."""
    if path in (None, STDIN):
        return
    target = Path(path)  # type: ignore[arg-type]
    if target.exists() and not target.is_file() and not target.is_dir():
        return  # a device or a pipe
    if target.is_dir():
        raise CommandFailed(f"cannot write {path}: it is a directory")
    if suffixes and target.suffix.lower() not in suffixes:
        listed = " or ".join(suffixes)
        raise UsageError(f"{option} writes {what} {listed} file, not `{target.suffix or path}`")
    parent = target.parent
    if not parent.is_dir():
        raise CommandFailed(f"cannot write {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise CommandFailed(f"cannot write {path}: permission denied")


# -------------------------------------------------------------- reporting
def stderr() -> TextIO:
    return sys.stderr


def color(args) -> bool | None:
    return {"always": True, "never": False}.get(getattr(args, "color", "auto"))


def print_diagnostics(args, diagnostics: list[Diagnostic], sources: dict[str, str], *,
                      show_summary: bool = True) -> None:
    """Diagnostics for people, on stderr (nothing when there are none)."""
    if not diagnostics:
        return
    from spdl.lang.render import print_text

    print_text(diagnostics, sources, stderr(), color=color(args), show_summary=show_summary)


def report(args, diagnostics: list[Diagnostic], sources: dict[str, str]) -> None:
    """Diagnostics of a command: with ``--format json`` and errors among them, a JSON list on
    stdout (as ``check --format json``); otherwise text on stderr (warnings never spoil stdout)."""
    if getattr(args, "format", "text") == "json" and has_errors(diagnostics):
        from spdl.lang.render import render_json

        sys.stdout.write(render_json(diagnostics))
        sys.stdout.flush()
    else:
        print_diagnostics(args, diagnostics, sources)


def message(text: str) -> None:
    print(text, file=stderr())


def error(text: str) -> None:
    message(f"error: {text}")


def has_errors(diagnostics: list[Diagnostic]) -> bool:
    return any(d.is_error for d in diagnostics)


def print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    sys.stdout.flush()


def num(value: float | None, digits: int = 6) -> str:
    """A number for people: ``43``, ``12.5``, ``0.306``; ``-`` for none."""
    if value is None:
        return "-"
    rounded = round(float(value), digits)
    if rounded == int(rounded) and abs(rounded) < 1e15:
        return str(int(rounded))
    return f"{rounded:.{digits}f}".rstrip("0").rstrip(".")


def significant(value: float | None, digits: int = 4) -> str:
    """A measured value for people: ``digits`` significant digits, the whole part never cut
    (``136.494728681131`` -> ``136.5``, ``4170`` -> ``4170``, ``123456.7`` -> ``123457``, ``0.030612`` ->
    ``0.03061``); ``-`` for none."""
    if value is None:
        return "-"
    x = float(value)
    if x == 0 or not math.isfinite(x):
        return "0" if x == 0 else str(x)
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(x))))
    return num(round(x, decimals), decimals)


def rounding_text(rounding: float, tick: float | None, unit: str) -> str:
    step = f"{num(tick)} {unit}".rstrip() if tick is not None else "one tick"
    if rounding <= 1e-9:
        return f"none: every duration is a whole number of {step} ticks"
    return f"durations rounded to ticks of {step}, by at most {num(rounding, 3)} {unit}".rstrip()


def console(args, stream: TextIO | None = None):
    from rich.console import Console

    from spdl.lang.render import console_for

    stream = stream or sys.stdout
    found = console_for(stream, color(args))
    if not found.is_terminal:  # a file or a pipe: no colour, and no wrapping at 80 columns
        found = Console(file=stream, highlight=False, soft_wrap=False, markup=False, emoji=False,
                        no_color=True, color_system=None, width=max(found.width, 200))
    return found


def print_table(args, title: str | None, columns: Sequence[str], rows: Sequence[Sequence[str]],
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
    out = console(args)
    if out.is_terminal:
        out.print(table)
    else:
        with out.capture() as capture:
            out.print(table)
        sys.stdout.write("".join(line.rstrip() + "\n" for line in capture.get().splitlines()))
    sys.stdout.flush()


# -------------------------------------------------------- argument types
def duration_arg(text: str) -> str:
    """``mean`` or a percentile ``pNN``, 0 < NN < 100."""
    from spdl.distributions import check_statistic

    try:
        return check_statistic(text)
    except ValueError as failure:
        raise argparse.ArgumentTypeError(str(failure)) from None


def objective_arg(text: str) -> list[str]:
    """Comma-separated criteria."""
    from spdl.backends.base import check_objective

    try:
        return check_objective(text)
    except ValueError as failure:
        raise argparse.ArgumentTypeError(str(failure)) from None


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


def seconds_arg(text: str) -> float:
    """A time limit: positive seconds."""
    return _positive(text, "the time limit is a number of seconds", "the time limit must be positive")


def _shown(text: str, limit: int = 40) -> str:
    """An argument as quoted in a message: at most ``limit`` characters (a 5,000-digit number is not echoed)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _whole(text: str) -> int | None:
    """``text`` as a whole number (``2_000_000`` and ``2,000,000`` are fine), ``None`` if it is not one;
    more than 30 digits count as far out of any range (``int`` refuses 4,300 and is slow long before)."""
    digits = text.strip().replace("_", "").replace(",", "")
    body = digits.removeprefix("-").removeprefix("+")
    if not body.isascii() or not body.isdigit():
        return None
    if len(body.lstrip("0")) > 30:
        return -(10**31) if digits.startswith("-") else 10**31
    return int(digits)


def count_arg(text: str) -> int:
    """A whole number of at least 1 (``2_000_000`` and ``2,000,000`` are fine)."""
    value = _whole(text)
    if value is None:
        raise argparse.ArgumentTypeError(f"expected a whole number, not `{_shown(text)}`")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1, not `{_shown(text)}`")
    return value


def count_upto(maximum: int, what: str, advice: str) -> Callable[[str], int]:
    """An argument type for a count of 1 to ``maximum`` ``what`` (``episodes``): a larger one is refused at
    once, saying the limit and ``advice`` (what to do instead), before any memory is spent on it."""
    def parse(text: str) -> int:
        value = count_arg(text)
        if value > maximum:
            raise argparse.ArgumentTypeError(f"at most {maximum:,} {what}, not `{_shown(text)}`; {advice}")
        return value

    parse.__name__ = f"{what.replace(' ', '_')}_arg"  # argparse names the type in its messages
    return parse


#: episodes one run may ask for (spdl.execution.MAX_EPISODES, episodes x policies; see there why)
MAX_EPISODES = _MAX_EPISODES
EPISODES_ADVICE = ("the mean's 95 % interval at 100,000 episodes is already ±0.6 % of the standard deviation; "
                   "for more, run again with another --seed")
episodes_arg = count_upto(MAX_EPISODES, "episodes", EPISODES_ADVICE)
#: local worker processes: each is a Python with the model (about 70 MB); more than the machine has CPUs
#: only adds memory, so the limit is generous and fixed (a cluster is `--ray`'s)
MAX_WORKERS = 256
workers_arg = count_upto(MAX_WORKERS, "worker processes", "for more machines use --ray ADDRESS")

#: the largest seed: CP-SAT's ``random_seed`` is a 32-bit signed integer, and numpy takes no negative seed
#: the seed range of every command (spdl.backends.base.MAX_SEED, repeated so the parser stays light)
MAX_SEED = 2**31 - 1


def seed_arg(text: str) -> int:
    """A random seed for every command that takes one: a whole number 0..2^31-1 (what CP-SAT and numpy both take)."""
    value = _whole(text)
    if value is None:
        raise argparse.ArgumentTypeError(f"the seed is a whole number from 0 to {MAX_SEED:,}, not `{_shown(text)}`")
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"the seed must be from 0 to {MAX_SEED:,} (2^31-1), not `{_shown(text)}`")
    return value


def small_probability_arg(text: str) -> float:
    """A probability in [0, 0.01)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not `{text}`") from None
    if not 0 <= value < 0.01:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 0.01), not `{text}`")
    return value


def deadline_arg(text: str) -> str:
    """A project deadline as given (``720``, ``12 min``); its unit is converted once the model is loaded."""
    if not text.strip() or len(text) > 60:
        raise argparse.ArgumentTypeError(f"a deadline is a time such as `720` or `12 min`, not `{text[:40]}`")
    return text.strip()


def deadline_value(text: str, unit: str) -> float:
    """``text`` (a number in the model's time unit ``unit``, or a number and a time unit) in model time units;
    a usage error saying what a deadline looks like otherwise."""
    from spdl.lang.units import TIME, UnitError, UnitSystem

    number, _, written = text.partition(" ")
    try:
        value = float(number)
    except ValueError:
        raise UsageError(f"--deadline: a time such as `720` or `12 min`, not `{text[:40]}`") from None
    factor = 1.0
    if written.strip():
        try:
            factor, dim = UnitSystem(time=unit).convert(written.strip())
        except UnitError as failure:
            raise UsageError(f"--deadline: {failure}") from None
        if dim != TIME:
            raise UsageError(f"--deadline: `{written.strip()}` is not a unit of time")
    value *= factor
    if not (value >= 0 and value < float("inf")):
        raise UsageError(f"--deadline: a finite time of at least 0, not `{text[:40]}`")
    return value
