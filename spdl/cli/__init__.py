"""The ``spdl`` command line: a thin face over :mod:`spdl.api` (arguments in, printing out).

Exit codes (every command):

* 0 — success (warnings allowed);
* 1 — the input has errors (diagnostics were printed), or ``fmt --check`` found files to reformat;
* 2 — usage errors: bad arguments, an unknown or unavailable target;
* 3 — an internal error (a bug in spdl; please report it).

Results go to stdout, diagnostics and messages to stderr; machine-readable
diagnostics (``check --format json|sarif|github``) go to stdout, and so do the
errors of a ``compile``, ``solve`` or ``verify`` run with ``--format json``.

One module per command group: :mod:`~spdl.cli.check` (check, fmt, schema, graph),
:mod:`~spdl.cli.compile`, :mod:`~spdl.cli.solve` (solve, verify, import),
:mod:`~spdl.cli.simulate`, :mod:`~spdl.cli.execute`, :mod:`~spdl.cli.sweep`, :mod:`~spdl.cli.mdp`,
:mod:`~spdl.cli.lsp`; what they share is in :mod:`~spdl.cli.common`. The command modules are imported when the
parser is built, not with this package (``spdl --version`` loads none of them). Targets and solve methods come from the
backend registry (:mod:`spdl.backends`).
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import gc
import importlib
import os
import re
import sys
from collections.abc import Callable, Sequence

from spdl import __version__
from spdl.cli.common import (
    EXIT_ERRORS,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    STDIN,
    STDIN_NAME,
    CommandFailed,
    Output,
    Source,
    StdoutFailed,
    UsageError,
    count_arg,
    error,
    message,
    positive_arg,
    print_diagnostics,
    read_source,
    reason,
)
from spdl.diagnostics import SpdlError

#: the command groups (modules of this package), in the order ``spdl --help`` lists their commands; imported when
#: the parser is built, so ``spdl --version`` imports none of them
GROUPS = ("check", "compile", "solve", "simulate", "execute", "sweep", "mdp", "lsp")
#: which group adds each command: a command line naming one builds only that group's parser (`spdl check` loads no
#: backend for `solve --method`'s help). A command missing here, or in the wrong group, is found by building them
#: all (slower, never wrong); tests/test_startup.py keeps this table equal to what the groups add.
COMMAND_GROUPS = {"check": "check", "fmt": "check", "schema": "check", "graph": "check", "compile": "compile",
                  "solve": "solve", "verify": "solve", "import": "solve", "simulate": "simulate",
                  "execute": "execute", "sweep": "sweep", "mdp": "mdp", "lsp": "lsp"}

_INVALID_CHOICE = re.compile(r"argument (?P<what>[^:]+): invalid choice: '(?P<given>[^']*)' \(choose from (?P<choices>.*)\)")


class _Parser(argparse.ArgumentParser):
    """Usage errors say which subcommand's ``--help`` to read, and suggest a close name; no option may
    be abbreviated (``--gant`` is not ``--gantt``: an abbreviation would change meaning when an option
    is added)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        """As argparse's, but an unknown argument is reported by the subcommand it was given to."""
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            parser = self._chosen(parsed)
            parser.error(parser._unknown(extras))
        return parsed

    def _chosen(self, parsed: argparse.Namespace) -> _Parser:
        """The subcommand's parser (this one when no command was given)."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                chosen = action.choices.get(getattr(parsed, action.dest, None) or "")
                if isinstance(chosen, _Parser):
                    return chosen
        return self

    def _unknown(self, extras: list[str]) -> str:
        """``unknown option `--time-limt`; did you mean `--time-limit`?`` (or an unexpected argument)."""
        option = next((e for e in extras if e.startswith("-") and e != STDIN), None)
        if option is None:
            return f"unexpected argument `{extras[0]}`"
        name = option.split("=", 1)[0] if option.startswith("--") else option
        known = [s for a in self._actions for s in a.option_strings]
        text = f"unknown option `{name}`"
        if name in ("-D", "--define", "--include-path") and self.prog != "spdl":
            return text + f": `{self.prog}` reads no model (only the commands that read one take it)"
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        if close:
            text += f"; did you mean `{close[0]}`?"
        return text

    def error(self, text: str):  # type: ignore[override]
        found = _INVALID_CHOICE.search(text)
        if found:
            choices = re.findall(r"'([^']*)'", found["choices"])
            given = found["given"]
            if found["what"] == "COMMAND":
                text = f"unknown command `{given}`"
            else:
                text = f"argument {found['what']}: invalid choice `{given}` (choose from {', '.join(choices)})"
            close = difflib.get_close_matches(given, choices, n=1)
            if close:
                text += f"; did you mean `{close[0]}`?"
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {text}\n(see `{self.prog} --help`)\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line's parser; with ``only`` (a command), one whose subparsers are only those of that
    command's group (the same parser for that command, without importing what the other groups list)."""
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

    common = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    common.add_argument("--color", choices=("auto", "always", "never"), default=argparse.SUPPRESS,
                        help="colour diagnostics: auto (only on a terminal, default), always, never")
    # only on the commands that read (compile) a model: not schema, import, fmt, lsp
    reading = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    reading.add_argument("-D", "--define", action="append", metavar="NAME=VALUE", default=argparse.SUPPRESS,
                         help="override a top-level `param` of the model with an .spd value (repeatable)")
    reading.add_argument("--include-path", action="append", metavar="DIR", default=argparse.SUPPRESS,
                         help="a folder includes may also read from (repeatable; by default only the top "
                              "file's folder and below: docs/language.md, Include)")

    def command(name: str, func: Callable[[argparse.Namespace], int], help: str, description: str, *,
                model: bool = True):
        """A subcommand; ``model=False`` for one that reads no model (no -D, no --include-path)."""
        parents = [common, reading] if model else [common]
        # typeshed types `parents` as the subparsers' parser_class; argparse takes any ArgumentParser
        p = sub.add_parser(name, help=help, description=description, parents=parents)  # type: ignore[arg-type]
        p.set_defaults(func=func)
        return p

    for group in GROUPS:
        if only is None or COMMAND_GROUPS.get(only) == group:
            importlib.import_module(f"spdl.cli.{group}").add_commands(command)
    if only is not None and only not in sub.choices:
        return build_parser()
    return parser


def _command_named(argv: list[str]) -> str | None:
    """The command ``argv`` runs when it names a known one before anything but ``--color``; else ``None`` (the
    top-level ``--help``, an unknown command, ...: those need every group's parser)."""
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--color":
            i += 2
            continue
        if arg.startswith("--color="):
            i += 1
            continue
        return arg if arg in COMMAND_GROUPS else None
    return None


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
    if argv == ["--version"]:  # answered before any command module loads (an editor or a hook asks often)
        print(f"spdl {__version__}")
        return EXIT_OK
    parser = build_parser(_command_named(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit:  # --help, --version, --list, usage errors
        return exit.code if isinstance(exit.code, int) else (EXIT_OK if exit.code is None else EXIT_USAGE)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    _tolerant_streams()
    stdout = sys.stdout
    if stdout is sys.__stdout__ and stdout is not None:
        sys.stdout = _GuardedStdout(stdout)  # type: ignore[assignment]
    try:
        with _collector_paused(args.command):
            code = args.func(args)
        sys.stdout.flush()
        return code
    except (KeyboardInterrupt, BrokenPipeError):
        raise
    except UsageError as failure:
        error(str(failure))
        return EXIT_USAGE
    except CommandFailed as failure:
        if isinstance(failure, StdoutFailed):
            _silence_stdout()
        error(str(failure))
        return EXIT_ERRORS
    except SpdlError as failure:  # an API call refused its input: show what it found
        print_diagnostics(args, failure.diagnostics, {})
        return EXIT_ERRORS
    except RecursionError:
        message("internal error: RecursionError: the input is nested too deeply (please report this)")
        return EXIT_INTERNAL
    except Exception as failure:
        message(f"internal error: {type(failure).__name__}: {failure} (please report this)")
        return EXIT_INTERNAL
    finally:
        if isinstance(sys.stdout, _GuardedStdout):
            sys.stdout = stdout


@contextlib.contextmanager
def _collector_paused(command: str | None):
    """The cyclic garbage collector paused through a language command (check, fmt, schema, graph): its imports
    (pydantic building the IR's classes, Lark its lexers) allocate many objects that all stay alive, and the
    collector's passes over them were a sixth of `spdl check`'s time. Their work is bounded by the source limits,
    and the front end runs with the collector paused anyway (:func:`spdl.lang.parser.gc_paused`); the solving
    commands run as before."""
    if COMMAND_GROUPS.get(command or "") != "check" or not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


class _GuardedStdout:
    """Standard output whose failed writes (``> /dev/full``: no space left) are a one-line error,
    not a traceback; a broken pipe (``| head``) stays a :class:`BrokenPipeError`, quiet as usual."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as failure:
            raise StdoutFailed(f"cannot write to standard output: {reason(failure)}") from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as failure:
            raise StdoutFailed(f"cannot write to standard output: {reason(failure)}") from None

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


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


__all__ = [
    "EXIT_ERRORS",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "STDIN",
    "STDIN_NAME",
    "CommandFailed",
    "Output",
    "Source",
    "UsageError",
    "build_parser",
    "count_arg",
    "main",
    "positive_arg",
    "read_source",
]
