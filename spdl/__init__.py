"""spdl: a declarative language and compiler for multi-robot assembly problems.

Every command is a function here: :func:`check`, :func:`compile`, :func:`solve`,
:func:`verify`, :func:`simulate`, :func:`execute`, :func:`sweep`, :func:`mdp` (see :mod:`spdl.api`). ``import spdl``
stays light: OR-Tools, Gymnasium and scipy load inside the functions that need them.
"""

from __future__ import annotations

import importlib as _importlib
import types as _types
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: every public name, and the module it comes from: loaded on first use (PEP 562), so ``import spdl`` and the
#: command line's start (``spdl --version``) pay for none of pydantic, networkx, numpy or Lark
_EXPORTS = {
    **dict.fromkeys(("ArgumentError", "Compilation", "InvalidScheduleError", "MdpResult", "StateError", "check",
                     "compile", "compile_source", "execute", "load", "loads", "schema", "simulate", "solve", "sweep",
                     "validate", "verify"), "spdl.api"),
    # the typed options of solve, execute and sweep (each passed through as one object)
    "SolveOptions": "spdl.backends.base",
    "ExecuteOptions": "spdl.execution.execute",
    "SweepOptions": "spdl.execution.sweep",
    **dict.fromkeys(("Diagnostic", "Severity", "Span", "SpdlError"), "spdl.diagnostics"),
    "Model": "spdl.ir",
    "format_source": "spdl.lang.format",
    "dumps": "spdl.lang.unparse",
}

if TYPE_CHECKING:
    from spdl.api import (
        ArgumentError,
        Compilation,
        InvalidScheduleError,
        MdpResult,
        StateError,
        check,
        compile,
        compile_source,
        execute,
        load,
        loads,
        schema,
        simulate,
        solve,
        sweep,
        validate,
        verify,
    )
    from spdl.backends.base import SolveOptions
    from spdl.diagnostics import Diagnostic, Severity, Span, SpdlError
    from spdl.execution.execute import ExecuteOptions
    from spdl.execution.sweep import SweepOptions
    from spdl.ir import Model
    from spdl.lang.format import format_source
    from spdl.lang.unparse import dumps


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'spdl' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


class _CallableMdpPackage(_types.ModuleType):
    """``spdl.mdp`` is both the package of the MDP backend and the API function :func:`spdl.api.mdp`:
    importing the subpackage rebinds the name ``spdl.mdp``, so the package itself is made callable."""

    def __call__(self, *args: Any, **kwargs: Any) -> MdpResult:
        from spdl.api import mdp as solve_mdp

        return solve_mdp(*args, **kwargs)


import spdl.mdp as mdp  # noqa: E402  (light: its names load on first use)

mdp.__class__ = _CallableMdpPackage

__all__ = [
    "ArgumentError",
    "Compilation",
    "Diagnostic",
    "ExecuteOptions",
    "InvalidScheduleError",
    "MdpResult",
    "Model",
    "Severity",
    "SolveOptions",
    "Span",
    "SpdlError",
    "StateError",
    "SweepOptions",
    "check",
    "compile",
    "compile_source",
    "dumps",
    "execute",
    "format_source",
    "load",
    "loads",
    "mdp",
    "schema",
    "simulate",
    "solve",
    "sweep",
    "validate",
    "verify",
    "__version__",
]
