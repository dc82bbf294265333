"""spdl: a declarative language and compiler for multi-robot assembly problems."""

from spdl.api import Compilation, check, compile_source, load, loads, validate
from spdl.diagnostics import Diagnostic, Severity, Span, SpdlError
from spdl.ir import Model
from spdl.lang.format import format_source
from spdl.lang.unparse import dumps

__version__ = "0.1.0"

__all__ = [
    "Compilation",
    "Diagnostic",
    "Model",
    "Severity",
    "Span",
    "SpdlError",
    "check",
    "compile_source",
    "dumps",
    "format_source",
    "load",
    "loads",
    "validate",
    "__version__",
]
