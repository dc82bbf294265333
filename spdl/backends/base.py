"""The backend interface: what a backend provides, the errors it raises, a base for text targets."""

from __future__ import annotations

import difflib
import io
import os
from abc import ABC, abstractmethod
from pathlib import Path
from typing import IO, Any, ClassVar, Protocol, runtime_checkable

from spdl import ir

ENTRY_POINT_GROUP = "spdl.backends"

#: targets the project plans but this version does not ship (said when one is asked for)
PLANNED: dict[str, str] = {
}


@runtime_checkable
class Backend(Protocol):
    """The interface every backend provides."""

    #: the ``--target`` name
    name: str
    #: one line for ``--help`` and error messages
    description: str
    #: suffixes of the files ``write`` produces, e.g. ``(".json",)``
    suffixes: tuple[str, ...]

    def compile(self, model: ir.Model, options: dict[str, Any]) -> object:
        """Turn a checked, error-free model into the backend's result."""
        ...

    def write(self, result: object, destination: str | os.PathLike[str] | IO[Any]) -> None:
        """Write a result of :meth:`compile` to a path or an open stream."""
        ...


# Optional, beyond the protocol (``spdl compile`` uses them when a backend has them):
#
# * ``check_output(path)`` raises :class:`OptionError` for a ``-o`` file the backend cannot
#   write (checked before the model is compiled);
# * ``summary(result) -> dict`` describes a result; ``spdl compile`` then prints the summary
#   (a table, or JSON with ``--format json``) instead of writing the result to stdout, and
#   writes the result only to an ``-o`` file (e.g. the binary CP-SAT model).


class BackendError(Exception):
    """A backend could not compile a model (the message is for the user)."""


class OptionError(BackendError):
    """An unknown or invalid backend option."""


class UnknownBackendError(LookupError):
    """No backend by this name is available."""

    def __init__(self, name: str, available: list[str]):
        self.name = name
        self.available = list(available)
        self.planned = name in PLANNED
        from spdl import __version__

        if self.planned:
            head = (f"target `{name}` ({PLANNED[name]}) is not available in this version of spdl "
                    f"({__version__})")
        else:
            head = f"unknown target `{name}`"
            close = difflib.get_close_matches(name, self.available, n=1)
            if close:
                head += f"; did you mean `{close[0]}`?"
        listed = ", ".join(self.available) if self.available else "none"
        super().__init__(f"{head}\navailable targets: {listed}")

    def __str__(self) -> str:
        return self.args[0]


class TextBackend(ABC):
    """A convenient base for backends whose result is text (``str``)."""

    name: ClassVar[str]
    description: ClassVar[str]
    suffixes: ClassVar[tuple[str, ...]]

    @abstractmethod
    def compile(self, model: ir.Model, options: dict[str, Any]) -> str: ...

    def write(self, result: object, destination: str | os.PathLike[str] | IO[Any]) -> None:
        text = str(result)
        if not text.endswith("\n"):
            text += "\n"
        if isinstance(destination, str | os.PathLike):
            Path(destination).write_text(text, encoding="utf-8", newline="")
        elif isinstance(destination, io.RawIOBase | io.BufferedIOBase):
            destination.write(text.encode("utf-8"))
        else:
            destination.write(text)

    def __repr__(self) -> str:
        return f"<spdl backend {self.name!r}>"
