"""The Python API: text or files in, a model or diagnostics out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError
from spdl.lang.checks import check_model
from spdl.lang.expand import Expanded, expand
from spdl.lang.lower import lower
from spdl.lang.parser import gc_paused


@dataclass
class Compilation:
    """Everything one front-end run produced: the model (if it lowered), every diagnostic, the parsed files."""

    model: ir.Model
    diagnostics: list[Diagnostic]
    expanded: Expanded

    @property
    def ok(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)


def compile_source(text: str, filename: str = "<input>", read=None) -> Compilation:
    with gc_paused():
        expanded = expand(text, filename, read)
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


def _read_path(path: str | Path) -> tuple[str, str]:
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8"), str(path)
    except FileNotFoundError:
        raise SpdlError([Diagnostic("E501", f"file not found: {path}")]) from None
    except (OSError, UnicodeDecodeError) as error:
        raise SpdlError([Diagnostic("E501", f"cannot read {path}: {error}")]) from None


def loads(text: str, filename: str = "<input>") -> ir.Model:
    """Parse, validate and lower ``text``; raise :class:`SpdlError` if it has errors."""
    result = compile_source(text, filename)
    if not result.ok:
        raise SpdlError(result.diagnostics)
    return result.model


def load(path: str | Path) -> ir.Model:
    text, name = _read_path(path)
    return loads(text, name)


def check(source: str | Path, filename: str | None = None) -> list[Diagnostic]:
    """Diagnostics for ``source``: a :class:`~pathlib.Path` is read, a ``str`` is the text itself.
    A built :class:`~spdl.ir.Model` can be checked with :func:`validate`."""
    if isinstance(source, Path):
        try:
            text, name = _read_path(source)
        except SpdlError as error:
            return error.diagnostics
        return compile_source(text, name).diagnostics
    return compile_source(source, filename or "<input>").diagnostics


def validate(model: ir.Model) -> list[Diagnostic]:
    """Semantic checks on a model built in Python (names, graph, staffing)."""
    return check_model(model)
