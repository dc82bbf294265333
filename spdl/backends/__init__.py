"""Backends: what ``spdl compile --target NAME`` turns a model into.

A backend is any object with the attributes of :class:`Backend`. The registry
is explicit and ordered: the built-in backends are registered below, in the
order ``available()`` lists them; third-party packages add theirs through the
entry-point group ``spdl.backends``, e.g. in their ``pyproject.toml``::

    [project.entry-points."spdl.backends"]
    mytarget = "my_package.spdl_backend:MyBackend"

The entry point may name a backend object, a backend class (instantiated
without arguments) or a factory function returning a backend. Plugins are
loaded on first use of :func:`get` or :func:`available`; a plugin that fails to
load is skipped and described by :func:`load_errors`, it never breaks the
built-in targets.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from spdl.backends.base import (
    ENTRY_POINT_GROUP,
    PLANNED,
    Backend,
    BackendError,
    OptionError,
    TextBackend,
    UnknownBackendError,
)

# --------------------------------------------------------------------- registry
_registry: dict[str, Backend] = {}
_plugins_loaded = False
_load_errors: list[LoadError] = []


@dataclass(frozen=True)
class LoadError:
    """A plugin from the entry-point group that could not be used."""

    entry_point: str
    value: str
    reason: str

    def __str__(self) -> str:
        return f"cannot load backend plugin `{self.entry_point}` ({self.value}): {self.reason}"


def _check(backend: object) -> Backend:
    missing = [a for a in ("name", "description", "suffixes", "compile", "write") if not hasattr(backend, a)]
    if missing:
        raise TypeError(f"{backend!r} is not a backend: it has no {', '.join(missing)}")
    if not isinstance(backend.name, str) or not backend.name:  # type: ignore[attr-defined]
        raise TypeError(f"{backend!r} is not a backend: its name must be a non-empty string")
    if not callable(backend.compile) or not callable(backend.write):  # type: ignore[attr-defined]
        raise TypeError(f"{backend!r} is not a backend: compile and write must be methods")
    return backend  # type: ignore[return-value]


def register(backend: Backend, *, replace: bool = False) -> Backend:
    """Add ``backend`` to the registry (after those already there); returns it."""
    backend = _check(backend)
    if backend.name in _registry and not replace and _registry[backend.name] is not backend:
        raise ValueError(f"a backend named `{backend.name}` is already registered")
    _registry[backend.name] = backend
    return backend


def unregister(name: str) -> None:
    _registry.pop(name, None)


def _instantiate(obj: object) -> object:
    if isinstance(obj, type):
        return obj()
    if not hasattr(obj, "compile") and callable(obj):
        return obj()
    return obj


def load_plugins(entry_points: Callable[[], Any] | None = None, *, force: bool = False) -> list[LoadError]:
    """Register the backends of the ``spdl.backends`` entry points (once); returns the failures."""
    global _plugins_loaded
    if _plugins_loaded and not force:
        return list(_load_errors)
    _plugins_loaded = True
    try:
        found = list(entry_points() if entry_points else metadata.entry_points(group=ENTRY_POINT_GROUP))
    except Exception as error:  # a broken installation must not break the built-in targets
        _load_errors.append(LoadError("*", ENTRY_POINT_GROUP, f"{type(error).__name__}: {error}"))
        return list(_load_errors)
    for ep in sorted(found, key=lambda e: e.name):
        where = getattr(ep, "value", "?")
        try:
            backend = _check(_instantiate(ep.load()))
        except Exception as error:
            _load_errors.append(LoadError(ep.name, where, f"{type(error).__name__}: {error}"))
            continue
        if backend.name in _registry and _registry[backend.name] is not backend:
            _load_errors.append(LoadError(ep.name, where, f"a backend named `{backend.name}` is already registered"))
            continue
        _registry[backend.name] = backend
    return list(_load_errors)


def load_errors() -> list[LoadError]:
    """Plugins that failed to load (after :func:`load_plugins`)."""
    return list(_load_errors)


def available() -> list[str]:
    """Names of every usable backend, in registration order."""
    load_plugins()
    return list(_registry)


def backends() -> list[Backend]:
    load_plugins()
    return list(_registry.values())


def get(name: str) -> Backend:
    """The backend called ``name``; :class:`UnknownBackendError` says what is available instead."""
    if name in _registry:
        return _registry[name]
    load_plugins()
    try:
        return _registry[name]
    except KeyError:
        raise UnknownBackendError(name, list(_registry)) from None


# built-in backends, in the order they are listed
from spdl.backends.cpsat_target import CpsatBackend  # noqa: E402
from spdl.backends.json_target import JsonBackend  # noqa: E402

register(JsonBackend())
register(CpsatBackend())

from spdl.backends.gym_target import GymBackend  # noqa: E402  (Gymnasium is imported on compile)

register(GymBackend())

from spdl.mdp.target import MdpBackend  # noqa: E402  (scipy is imported on compile)

register(MdpBackend())

__all__ = [
    "ENTRY_POINT_GROUP",
    "PLANNED",
    "Backend",
    "BackendError",
    "LoadError",
    "OptionError",
    "TextBackend",
    "UnknownBackendError",
    "available",
    "backends",
    "get",
    "load_errors",
    "load_plugins",
    "register",
    "unregister",
]
