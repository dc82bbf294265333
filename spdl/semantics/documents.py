"""One strict reader for the JSON documents the commands take (schedules, snapshots).

A document comes from a user or another tool, so nothing in it is trusted: the
file must be a regular file under a size cap, valid UTF-8 JSON without duplicate
keys, and valid against its pydantic model. Every problem becomes one coded
:class:`~spdl.diagnostics.Diagnostic` that lists each wrong field by its JSON
path (``in_progress[1].until``), so no exception reaches a user.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails, PydanticCustomError

from spdl.diagnostics import Diagnostic, Span

T = TypeVar("T", bound=BaseModel)

#: the largest document read (bytes): far above any real schedule, far below what exhausts memory
MAX_BYTES = 64 * 1024 * 1024
#: how many wrong fields one diagnostic lists before "... and N more"
MAX_PROBLEMS = 50
#: brackets nested deeper than this are refused before parsing (no valid document comes close;
#: the recursion limit would otherwise decide, and it depends on the caller's stack)
MAX_DEPTH = 64
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def nesting_depth(text: str) -> int:
    """The deepest bracket nesting of JSON ``text`` (strings skipped), in linear time."""
    import numpy as np

    stripped = _STRING.sub("", text).encode("utf-8", "replace")
    codes = np.frombuffer(stripped, dtype=np.uint8)
    steps = np.isin(codes, (ord("["), ord("{"))).astype(np.int32) - np.isin(codes, (ord("]"), ord("}")))
    return int(np.cumsum(steps).max(initial=0))
#: integer literals longer than this are read as floats (Python refuses to parse huge ints)
_MAX_INT_DIGITS = 300
#: the largest magnitude of any number in a document: 2^53, where floats stop counting whole numbers
#: exactly (a time of 1e16, a coordinate of 1e20 or an `until` of 1e300 would overflow every backend's
#: integer ticks); the model-dependent limits (times in ticks) are checked where the model is known
MAX_NUMBER = 2**53
#: the JSON Schema dialect the documents' ``model_json_schema()`` produce
JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
HELP = "the format is documented in docs/backends/cpsat.md"
STDIN = "-"
_PLAIN_KEY = re.compile(r"[A-Za-z_][\w#-]*")
STDIN_NAME = "<stdin>"


def read_document(source: str | os.PathLike[str], cls: type[T], code: str, what: str, *,
                  text: str | None = None, max_bytes: int = MAX_BYTES) -> tuple[T | None, list[Diagnostic]]:
    """``(document, [])``, or ``(None, diagnostics)`` saying everything wrong with it.

    ``source`` is a path, or ``-`` for stdin; with ``text`` it is only the name
    the diagnostics use. ``code`` (``E701``, ``E702``) and ``what`` (``snapshot``,
    ``schedule``) word the diagnostics. Never raises for bad input.
    """
    value, diagnostics, _ = read_document_source(source, cls, code, what, text=text, max_bytes=max_bytes)
    return value, diagnostics


def read_document_source(source: str | os.PathLike[str], cls: type[T], code: str, what: str, *,
                         text: str | None = None, max_bytes: int = MAX_BYTES
                         ) -> tuple[T | None, list[Diagnostic], dict[str, str]]:
    """:func:`read_document` plus ``{name: text}`` of what was read, for rendering a JSON
    syntax error's source line (what the command line's JSON readers render a syntax error with)."""
    name = STDIN_NAME if text is None and str(source) == STDIN else str(source)
    if text is None:
        text, reason = _read_text(str(source), max_bytes)
        if text is None:
            return None, [Diagnostic(code, f"cannot read {what} {name}: {reason}")], {}
    elif len(text) > max_bytes:
        return None, [Diagnostic(code, f"cannot read {what} {name}: it is larger than {_size(max_bytes)}")], {}
    sources = {name: text}
    value, diagnostics = parse_document(text, cls, code, what, name)
    return value, diagnostics, sources


def parse_document(text: str, cls: type[T], code: str, what: str, name: str = "<text>"
                   ) -> tuple[T | None, list[Diagnostic]]:
    """Validate JSON ``text`` as ``cls``: the parsing and validation half of :func:`read_document`."""
    literals: dict[int, str] = {}
    keep: list[float | int] = []  # keeps the numbers alive so their ids stay theirs
    duplicates: list[tuple[dict[str, Any], str]] = []
    huge: set[int] = set()  # ids of finite numbers beyond MAX_NUMBER

    def number(literal: str) -> float:
        value = float(literal)
        if not math.isfinite(value) or abs(value) > MAX_NUMBER:
            literals[id(value)] = literal
            keep.append(value)
            if literal not in ("NaN", "Infinity", "-Infinity"):  # 1e400, 5,000 digits: a number, too large
                huge.add(id(value))
        return value

    def integer(literal: str) -> int | float:
        if len(literal) > _MAX_INT_DIGITS:
            return number(literal)
        value = int(literal)
        if abs(value) > MAX_NUMBER:  # never a small int, so its id is its own
            literals[id(value)] = literal
            keep.append(value)
            huge.add(id(value))
        return value

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        result: dict[str, Any] = {}
        for key, value in items:
            if key in result:
                duplicates.append((result, key))
            result[key] = value
        return result

    text = text.removeprefix("\ufeff")
    if nesting_depth(text) > MAX_DEPTH:
        return None, [Diagnostic(code, f"{what} {name} is nested too deeply (more than {MAX_DEPTH} levels)")]
    try:
        data = json.loads(text, parse_float=number, parse_int=integer, parse_constant=number,
                          object_pairs_hook=pairs)
    except json.JSONDecodeError as error:
        span = Span(name, error.lineno, error.colno, error.lineno, error.colno + 1)
        return None, [Diagnostic(code, f"{what} {name} is not valid JSON: {error.msg}", span, help=HELP)]
    except RecursionError:
        return None, [Diagnostic(code, f"{what} {name} is nested too deeply")]
    except ValueError as error:  # anything else the decoder refuses
        return None, [Diagnostic(code, f"{what} {name} is not valid JSON: {error}")]
    problems: list[tuple[str, str]] = []
    unshown = 0
    if duplicates:
        paths = _paths_of({id(d) for d, _ in duplicates}, data)
        problems += [(_join(paths.get(id(d), ()), key), "duplicate key") for d, key in duplicates]
    too_large = {json_path(loc): loc for loc in _paths_of(huge, data).values()} if huge else {}
    problems += [(path, f"{_preview(_at(data, loc), literals)} is too large: a number in a {what} is from -2^53 "
                        f"to 2^53 (±{MAX_NUMBER:.4g})") for path, loc in too_large.items()]
    value: T | None = None
    try:
        try:
            value = cls.model_validate(data, strict=True)
        except ValidationError as error:
            errors = error.errors(include_url=False)
            unshown = max(0, len(errors) - MAX_PROBLEMS)  # counted, not formatted: a garbage file has many
            for p in errors[:MAX_PROBLEMS]:
                loc = tuple(p.get("loc", ()))
                if p.get("type") == "inconsistent":
                    problems += [(json_path(loc + tuple(sub)), message) for sub, message in p["ctx"]["problems"]]
                elif json_path(loc) not in too_large:  # said already, better
                    problems.append((json_path(loc), _message(p, literals)))
    except RecursionError:
        return None, [Diagnostic(code, f"{what} {name} is nested too deeply")]
    if problems:
        return None, [problems_diagnostic(problems, name, code, what, unshown)]
    return value, []


def _at(data: object, loc: Loc) -> object:
    """The value at ``loc`` in parsed JSON ``data``."""
    for part in loc:
        data = data[part]  # type: ignore[index]
    return data


Loc = tuple[int | str, ...]


def inconsistent(problems: Sequence[tuple[Loc, str]]) -> PydanticCustomError:
    """The error a model validator raises for contradictions between fields: each problem at its
    own location below the validated object, which :func:`parse_document` reports separately."""
    text = "; ".join(f"{json_path(loc)}: {message}" if loc else message for loc, message in problems)
    return PydanticCustomError("inconsistent", "{text}", {"text": text, "problems": list(problems)})


def problems_diagnostic(problems: Sequence[tuple[str, str]], name: str, code: str, what: str,
                        unshown: int = 0) -> Diagnostic:
    """``(path, message)`` pairs as one diagnostic with a note per problem (``unshown`` more counted only)."""
    notes = [f"{where}: {message}" for where, message in problems[:MAX_PROBLEMS]]
    total = len(problems) + unshown
    if total > len(notes):
        notes.append(f"... and {total - len(notes)} more")
    count = f"{total} problem{'s' if total != 1 else ''}"
    return Diagnostic(code, f"{what} {name} is invalid ({count})", notes=notes, help=HELP)


def json_path(loc: Sequence[int | str]) -> str:
    """A pydantic location as a JSON path: ``("in_progress", 1, "until")`` → ``in_progress[1].until``."""
    path = ""
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif not _PLAIN_KEY.fullmatch(str(part)):
            path += f"[{json.dumps(str(part), ensure_ascii=False)}]"  # a key with dots or spaces stays one key
        else:
            path += f".{part}" if path else str(part)
    return path or "the file"


def _join(loc: Sequence[int | str], key: str) -> str:
    return json_path([*loc, key])


def _message(problem: ErrorDetails, literals: dict[int, str]) -> str:
    message = problem.get("msg", "invalid")
    kind = problem.get("type")
    if kind == "extra_forbidden":
        return "unknown field"
    if kind != "missing" and "input" in problem:
        message += f" (found {_preview(problem['input'], literals)})"
    return message


def _preview(value: object, literals: dict[int, str], limit: int = 40, depth: int = 0) -> str:
    """A short JSON rendering of a wrong value (bounded however large or deep it is)."""
    if isinstance(value, list | dict) and depth >= 2:
        shown = "[...]" if isinstance(value, list) else "{...}"
    elif isinstance(value, float) and id(value) in literals:
        shown = literals[id(value)]
    elif isinstance(value, float) and not math.isfinite(value):
        shown = "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    elif isinstance(value, str | int | float | bool) or value is None:
        shown = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, list):
        items = ", ".join(_preview(v, literals, limit, depth + 1) for v in value[:4])
        shown = "[" + items + (", ...]" if len(value) > 4 else "]")
    elif isinstance(value, dict):
        shown = "{" + ", ".join(f"{json.dumps(str(k), ensure_ascii=False)}: ..." for k in list(value)[:4])
        shown += ", ...}" if len(value) > 4 else "}"
    else:
        shown = str(value)
    return shown if len(shown) <= limit else shown[: limit - 3] + "..."


def _paths_of(wanted: set[int], data: object) -> dict[int, Loc]:
    """The location of each object whose id is in ``wanted`` (iterative: documents may be deep)."""
    found: dict[int, Loc] = {}
    stack: list[tuple[object, Loc]] = [(data, ())]
    while stack and len(found) < len(wanted):
        node, loc = stack.pop()
        if id(node) in wanted:
            found[id(node)] = loc
        if isinstance(node, dict):
            stack += [(v, (*loc, k)) for k, v in node.items()]
        elif isinstance(node, list):
            stack += [(v, (*loc, i)) for i, v in enumerate(node)]
    return found


def _read_text(path: str, max_bytes: int) -> tuple[str | None, str]:
    """The file's text, or ``None`` and why not (missing, not a regular file, too large, not UTF-8)."""
    try:
        if path == STDIN:
            if sys.stdin is None:
                return None, "there is no standard input"
            stream = sys.stdin.buffer if hasattr(sys.stdin, "buffer") else sys.stdin
            data = stream.read(max_bytes + 1)
        else:
            info = os.stat(path)
            if stat.S_ISDIR(info.st_mode):
                return None, "it is a directory"
            if not stat.S_ISREG(info.st_mode):
                return None, "it is not a regular file"
            if info.st_size > max_bytes:
                return None, f"it is larger than {_size(max_bytes)}"
            with Path(path).open("rb") as handle:
                data = handle.read(max_bytes + 1)
    except FileNotFoundError:
        return None, "file not found"
    except PermissionError:
        return None, "permission denied"
    except (OSError, ValueError) as error:  # ValueError: a path with a NUL byte
        return None, getattr(error, "strerror", None) or str(error)
    if len(data) > max_bytes:
        return None, f"it is larger than {_size(max_bytes)}"
    if isinstance(data, str):
        return data, ""
    try:
        return data.decode("utf-8-sig"), ""
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        return None, f"it is not UTF-8 text (invalid byte on line {line})"


def _size(n: int) -> str:
    return f"{n // (1024 * 1024)} MiB" if n >= 1024 * 1024 and n % (1024 * 1024) == 0 else f"{n} bytes"
