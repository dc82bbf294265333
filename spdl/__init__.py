"""spdl: a declarative language and compiler for multi-robot assembly problems.

Every command is a function here: :func:`check`, :func:`compile`, :func:`solve`,
:func:`verify`, :func:`simulate`, :func:`mdp` (see :mod:`spdl.api`). ``import spdl``
stays light: OR-Tools, Gymnasium and scipy load inside the functions that need them.
"""

import types as _types

from spdl.api import (
    ArgumentError,
    Compilation,
    InvalidScheduleError,
    MdpResult,
    StateError,
    check,
    compile,
    compile_source,
    load,
    loads,
    schema,
    simulate,
    solve,
    validate,
    verify,
)
from spdl.api import mdp as _solve_mdp
from spdl.diagnostics import Diagnostic, Severity, Span, SpdlError
from spdl.ir import Model
from spdl.lang.format import format_source
from spdl.lang.unparse import dumps

__version__ = "0.1.0"


class _CallableMdpPackage(_types.ModuleType):
    """``spdl.mdp`` is both the package of the MDP backend and the API function :func:`spdl.api.mdp`:
    importing the subpackage rebinds the name ``spdl.mdp``, so the package itself is made callable."""

    def __call__(self, *args, **kwargs) -> MdpResult:
        return _solve_mdp(*args, **kwargs)


import spdl.mdp as mdp  # noqa: E402  (light: its names load on first use)

mdp.__class__ = _CallableMdpPackage

__all__ = [
    "ArgumentError",
    "Compilation",
    "Diagnostic",
    "InvalidScheduleError",
    "MdpResult",
    "Model",
    "Severity",
    "Span",
    "SpdlError",
    "StateError",
    "check",
    "compile",
    "compile_source",
    "dumps",
    "format_source",
    "load",
    "loads",
    "mdp",
    "schema",
    "simulate",
    "solve",
    "validate",
    "verify",
    "__version__",
]
