"""The front end as one call: text or a file in, a lowered model and every diagnostic out.

Expand (parse, includes, ``param``), lower, check, in that order, with the diagnostics sorted by place and
deduplicated. It is a language stage: backends that need a model from text (the Gymnasium env) import it
from here, below :mod:`spdl.api`, which re-exports it (``spdl.load``, ``spdl.check``, ...).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.lang.checks import check_model
from spdl.lang.expand import Expanded, expand
from spdl.lang.lower import lower
from spdl.lang.parser import gc_paused
from spdl.lang.sources import SourceError, decode_source, input_problem, read_source_file


@dataclass
class Compilation:
    """Everything one front-end run produced: the model (if it lowered), every diagnostic, the parsed files."""

    model: ir.Model
    diagnostics: list[Diagnostic]
    expanded: Expanded

    @property
    def ok(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)


def compile_source(text: str, filename: str = "<input>", read=None, *,
                   include_path: Sequence[str | os.PathLike[str]] | None = None, max_bytes: int | None = None,
                   params: dict[str, str] | None = None) -> Compilation:
    """The front end on ``text``. Includes may read ``.spd`` files below the folder of ``filename``
    (standard input: the working directory) and below ``include_path``; ``max_bytes`` caps all
    sources together (default 16 MiB or ``$SPDL_MAX_SOURCE_BYTES``). ``params`` overrides top-level
    ``param`` declarations (``{"n_arms": "3", "speed": "0.5 m/s"}``: .spd values, as ``-D`` gives them;
    a bad one is a diagnostic located in the pseudo-file ``<-D NAME>``)."""
    with gc_paused():
        expanded = expand(text, filename, read, include_path, max_bytes, params)
        diagnostics = list(expanded.diagnostics)
        model, lowering = lower(expanded)
        diagnostics += lowering
        diagnostics += check_model(model)
    diagnostics.sort(key=_order)
    return Compilation(model, _dedupe(diagnostics), expanded)


def _order(d: Diagnostic):
    s = d.span
    return (s.file, s.line, s.column, d.code) if s else ("", 0, 0, d.code)


def _dedupe(diagnostics: list[Diagnostic]) -> list[Diagnostic]:
    seen, out = set(), []
    for d in diagnostics:
        key = (d.code, d.message, d.span)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def _read_path(path: str | os.PathLike[str], max_bytes: int | None = None) -> tuple[str, str]:
    """A file the user named: regular files only, size-capped; SpdlError (E505 when it cannot be read)."""
    try:
        return read_source_file(path, max_bytes), str(path)
    except SourceError as refused:
        raise SpdlError([input_problem(refused, str(path))]) from None


def loads(text: str | bytes, filename: str = "<input>", *, include_path: Sequence[str | os.PathLike[str]] | None = None,
          max_bytes: int | None = None) -> ir.Model:
    """Parse, validate and lower ``text`` (bytes are UTF-8); raise :class:`SpdlError` if it has errors,
    :class:`TypeError` for an argument of the wrong type."""
    _check_options("loads", filename, include_path, max_bytes)
    source = _source_text("loads", "text", text, filename)
    result = compile_source(source, filename, include_path=include_path, max_bytes=max_bytes)
    if not result.ok:
        raise SpdlError(result.diagnostics)
    return result.model


def load(path: str | os.PathLike[str], *, include_path: Sequence[str | os.PathLike[str]] | None = None,
         max_bytes: int | None = None) -> ir.Model:
    """Read, parse, validate and lower the ``.spd`` file ``path``; raise :class:`SpdlError` if it has errors."""
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"spdl.load(): `path` must be a str or os.PathLike (a file's path), not {_type_name(path)}"
                        + ("; use spdl.loads() for a model's text" if isinstance(path, bytes) else ""))
    _check_options("load", "<input>", include_path, max_bytes)
    text, name = _read_path(path, max_bytes)
    return loads(text, name, include_path=include_path, max_bytes=max_bytes)


def check(source: str | bytes | Path, filename: str | None = None, *,
          include_path: Sequence[str | os.PathLike[str]] | None = None, max_bytes: int | None = None) -> list[Diagnostic]:
    """Diagnostics for ``source``: a :class:`~pathlib.Path` is read, a ``str`` is the text itself, ``bytes`` are
    UTF-8 text. Bad input is diagnostics, never an exception; an argument of the wrong type is a :class:`TypeError`.
    Text is held to the limits a file is (the 16 MiB source cap, tokens, declarations).
    A built :class:`~spdl.ir.Model` can be checked with :func:`validate`."""
    _check_options("check", filename, include_path, max_bytes)
    if isinstance(source, os.PathLike):
        try:
            text, name = _read_path(source, max_bytes)
        except SpdlError as error:
            return error.diagnostics
        return compile_source(text, name, include_path=include_path, max_bytes=max_bytes).diagnostics
    try:
        text = _source_text("check", "source", source, filename or "<input>")
    except SpdlError as error:
        return error.diagnostics
    return compile_source(text, filename or "<input>", include_path=include_path, max_bytes=max_bytes).diagnostics


def _type_name(value: object) -> str:
    return "None" if value is None else type(value).__name__


def _source_text(function: str, parameter: str, value: object, name: str) -> str:
    """``value`` as source text: a str as it is, bytes decoded as UTF-8 (a BOM dropped; invalid UTF-8
    raises :class:`SpdlError` with a located E501); anything else a TypeError naming ``parameter``."""
    if isinstance(value, str):
        return value
    if isinstance(value, bytes | bytearray | memoryview):
        return decode_source(bytes(value), name)
    hint = "; pass a pathlib.Path to read a file" if function == "check" else ""
    raise TypeError(f"spdl.{function}(): `{parameter}` must be a str or bytes (the model's text), "
                    f"not {_type_name(value)}{hint if function == 'check' else '; use spdl.load() to read a file'}")


def _check_options(function: str, filename: object, include_path: object, max_bytes: object) -> None:
    """TypeErrors for the keyword arguments shared by check, load and loads (a str as ``include_path``
    would otherwise be read as one folder per character)."""
    if filename is not None and not isinstance(filename, str):
        raise TypeError(f"spdl.{function}(): `filename` must be a str, not {_type_name(filename)}")
    if include_path is not None and (isinstance(include_path, str | bytes | os.PathLike)
                                     or not isinstance(include_path, Sequence | set | frozenset)):
        raise TypeError(f"spdl.{function}(): `include_path` must be a list of folders, not {_type_name(include_path)}")
    if max_bytes is not None and (isinstance(max_bytes, bool) or not isinstance(max_bytes, int)):
        raise TypeError(f"spdl.{function}(): `max_bytes` must be an int or None, not {_type_name(max_bytes)}")


def validate(model: ir.Model) -> list[Diagnostic]:
    """Semantic checks on a model built in Python (names, graph, staffing)."""
    return check_model(model)


__all__ = ["Compilation", "check", "compile_source", "load", "loads", "validate"]
