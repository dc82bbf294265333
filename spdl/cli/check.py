"""``spdl check``, ``fmt``, ``schema`` and ``graph``: the language-facing commands."""

from __future__ import annotations

import json
import os
import sys

from spdl.cli.common import (
    EXIT_ERRORS,
    EXIT_OK,
    EXIT_USAGE,
    STDIN,
    STDIN_NAME,
    CommandFailed,
    Output,
    check_output_path,
    compile_text,
    compiled_model,
    defines,
    error,
    has_errors,
    message,
    print_diagnostics,
    read_source,
    refuse_replacing_inputs,
    stdin_once,
    write_file,
)
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.lang.render import FORMATS


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'s' if n != 1 else ''}"


def cmd_check(args) -> int:
    from spdl.lang import render

    diagnostics: list[Diagnostic] = []
    sources: dict[str, str] = {}
    files = stdin_once(args.files)
    for arg in files:
        source = read_source(arg)
        if source.text is None:
            diagnostics += source.diagnostics
            continue
        compilation, found = compile_text(source, defines(args), getattr(args, "include_path", None))
        sources.update(found)
        diagnostics += compilation.diagnostics
    failed = has_errors(diagnostics)
    if args.format == "text":
        # all well: one line, as ruff says "All checks passed!"; with errors the renderer counts them
        print_diagnostics(args, diagnostics, sources, show_summary=failed)
        if not failed:
            warnings = sum(1 for d in diagnostics if not d.is_error)
            message(f"{_plural(len(files), 'file')} checked: no errors"
                    + (f", {_plural(warnings, 'warning')}" if warnings else ""))
    elif args.format == "json":
        sys.stdout.write(render.render_json(diagnostics))
    elif args.format == "sarif":
        sys.stdout.write(render.render_sarif(diagnostics))
    else:
        sys.stdout.write(render.render_github(diagnostics))
    return EXIT_ERRORS if failed else EXIT_OK


def cmd_schema(args) -> int:
    from spdl import api

    kind = "schedule" if args.schedule else "snapshot" if args.snapshot else "model"
    check_output_path(args.output)
    Output(args.output).write_text(json.dumps(api.schema(kind), indent=2, ensure_ascii=False))
    return EXIT_OK


def cmd_graph(args) -> int:
    from spdl.lang.graph import to_dot

    refuse_replacing_inputs({"-o": args.output}, {"FILE": args.file})
    check_output_path(args.output)
    model = compiled_model(args)
    if model is None:
        return EXIT_ERRORS
    Output(args.output).write_text(to_dot(model))
    return EXIT_OK


def cmd_fmt(args) -> int:
    try:
        from spdl.lang.format import format_source
    except ModuleNotFoundError as failure:
        if failure.name not in ("spdl.lang.format",):
            raise
        error("`spdl fmt` is not available: this installation has no formatter (spdl.lang.format)")
        return EXIT_USAGE

    files = stdin_once(args.files)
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
        except SpdlError as refused:
            diagnostics += refused.diagnostics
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
            try:  # atomically: a failed write (a full disk) leaves the file as it was
                write_file(arg, formatted)
            except CommandFailed as failure:
                error(str(failure))
                failed += 1
                continue
            print(f"reformatted {arg}")
        changed += differs
        unchanged += not differs
    print_diagnostics(args, diagnostics, sources)
    if not (len(files) == 1 and files[0] == STDIN and not args.check):
        message(_fmt_summary(changed, unchanged, failed, args.check))
    if failed or (args.check and changed):
        return EXIT_ERRORS
    return EXIT_OK


def _fmt_summary(changed: int, unchanged: int, failed: int, check: bool) -> str:
    parts = []
    if changed:
        parts.append(f"{_plural(changed, 'file')} {'would be reformatted' if check else 'reformatted'}")
    if unchanged:
        parts.append(f"{_plural(unchanged, 'file')} {'already formatted' if check else 'left unchanged'}")
    if failed:
        parts.append(f"{_plural(failed, 'file')} could not be formatted")
    return ", ".join(parts) or "no files"


def add_commands(command) -> None:
    """Register check, fmt, schema and graph (``command(name, func, help, description)`` makes a subparser)."""
    p = command("check", cmd_check, "check models and report diagnostics",
                "Check .spd files (`-`: standard input) and report every diagnostic; a clean run says how many "
                "files it checked. Exit 0 if there are no errors (warnings allowed), 1 if there are.")
    p.add_argument("files", nargs="+", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("--format", choices=FORMATS, default="text",
                   help="text (for people, on stderr; default), or on stdout: json (a list of diagnostics), "
                        "sarif (SARIF 2.1.0), github (GitHub Actions annotations)")

    p = command("fmt", cmd_fmt, "format models in place",
                "Format .spd files in place (only files that change are written, each atomically: a failed "
                "write leaves the file as it was). `-` formats standard input to standard output.", model=False)
    p.add_argument("files", nargs="+", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("--check", action="store_true",
                   help="change nothing; list the files that would be reformatted and exit 1 if there are any")

    p = command("schema", cmd_schema, "print a JSON Schema (the IR, a schedule, a snapshot)",
                "Print the JSON Schema of the IR, i.e. of `spdl compile --target json` output; with --schedule, "
                "of a schedule (`spdl solve -o`, `spdl verify`); with --snapshot, of a snapshot (`--state`).",
                model=False)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--schedule", action="store_true", help="the schema of a schedule file")
    which.add_argument("--snapshot", action="store_true", help="the schema of a snapshot file")
    p.add_argument("-o", "--output", metavar="OUT", help="write here instead of standard output")

    p = command("graph", cmd_graph, "draw the precedence graph (Graphviz DOT)",
                "Print the precedence graph of a model as Graphviz DOT: one node per job, "
                "continuity arcs in bold blue. Render it with e.g. `dot -Tsvg`.")
    p.add_argument("file", metavar="FILE", help="a .spd file, or - for standard input")
    p.add_argument("-o", "--output", metavar="OUT.dot", help="write here instead of standard output")


__all__ = ["add_commands", "cmd_check", "cmd_fmt", "cmd_graph", "cmd_schema"]
