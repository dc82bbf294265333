"""The ``cpsat`` target: the scheduling problem as an OR-Tools CP-SAT model.

``spdl compile FILE --target cpsat -o model.pb`` writes the ``CpModelProto``
that :func:`spdl.backends.cpsat.compile_model` builds (``.pb`` binary,
``.pbtxt`` protobuf text), minimising the model's first objective criterion,
and prints a summary of it. ``spdl solve`` solves the same model.

OR-Tools is imported only when a model is compiled, so listing the targets or
compiling to ``json`` does not pay for it.
"""

from __future__ import annotations

import io
import os
import re
import tempfile
from pathlib import Path
from typing import IO, Any

from spdl import ir
from spdl.backends.base import BackendError, OptionError

#: ``mean``, or a quantile in whole percent ``p1`` .. ``p99``
DURATION = re.compile(r"mean|p([1-9]|[1-9][0-9])")
OBJECTIVES = ("makespan", "weighted_completion", "travel")
TRUE = ("1", "true", "yes", "on")
FALSE = ("0", "false", "no", "off")


def check_duration(value: str) -> str:
    """``value`` if it names a duration statistic; :class:`ValueError` otherwise."""
    if not isinstance(value, str) or not DURATION.fullmatch(value):
        raise ValueError(f"the duration statistic is `mean` or a percentile `p1` .. `p99` (e.g. `p90`), not `{value}`")
    return value


def check_objective(value: str | list[str]) -> list[str]:
    """``makespan,travel`` → ``["makespan", "travel"]``; :class:`ValueError` for unknown criteria."""
    items = value if isinstance(value, list) else [v.strip() for v in str(value).split(",")]
    if not items or any(not v for v in items):
        raise ValueError(f"an objective is a comma-separated list of {', '.join(OBJECTIVES)}")
    for item in items:
        if item not in OBJECTIVES:
            raise ValueError(f"unknown objective `{item}`; use {', '.join(OBJECTIVES)} (comma-separated)")
    if len(set(items)) != len(items):
        raise ValueError("an objective criterion is listed twice")
    return items


class CpsatBackend:
    name = "cpsat"
    description = "a CP-SAT model (OR-Tools) of the scheduling problem: .pb binary or .pbtxt text"
    suffixes = (".pb", ".pbtxt")

    #: option → what it does
    options = {
        "duration": "the duration statistic: mean (default) or p1 .. p99",
        "objective": "criteria to minimise, comma-separated (default: the model's); the first is the objective",
        "warm_start": "hint the model with a dispatcher's schedule (default true)",
        "improve_seconds": "seconds of local search on the warm start (default 0 when compiling)",
        "seed": "the random seed of the local search (default 0)",
    }

    # ------------------------------------------------------------------ compile
    def compile(self, model: ir.Model, options: dict[str, Any] | None = None):
        """A :class:`spdl.backends.cpsat.Compiled` (``.cp`` is the CpModel)."""
        settings = self._options(dict(options or {}))
        try:
            from spdl.backends import cpsat
        except ImportError as error:  # pragma: no cover - ortools is a dependency
            raise BackendError(f"the cpsat target needs OR-Tools (pip install ortools): {error}") from None
        compiled = cpsat.compile_model(model, cpsat.Options(**settings))
        criteria = list(settings.get("objective") or model.objective)
        if compiled.jobs:
            compiled.cp.minimize(compiled.objectives[criteria[0]])
        compiled.criteria = criteria  # type: ignore[attr-defined]
        return compiled

    def _options(self, options: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise OptionError(f"the cpsat target has no option {', '.join(f'`{u}`' for u in unknown)}; "
                              f"options: {', '.join(self.options)}")
        settings: dict[str, Any] = {"improve_seconds": 0.0}
        try:
            if "duration" in options:
                settings["duration"] = check_duration(options["duration"])
            if "objective" in options:
                settings["objective"] = check_objective(options["objective"])
        except ValueError as error:
            raise OptionError(str(error)) from None
        if "warm_start" in options:
            value = str(options["warm_start"]).strip().lower()
            if value not in TRUE + FALSE:
                raise OptionError(f"`warm_start` is true or false, not {options['warm_start']!r}")
            settings["warm_start"] = value in TRUE
        if "improve_seconds" in options:
            try:
                seconds = float(options["improve_seconds"])
            except (TypeError, ValueError):
                raise OptionError(f"`improve_seconds` must be a number, not {options['improve_seconds']!r}") from None
            if not 0 <= seconds < float("inf"):
                raise OptionError("`improve_seconds` must be zero or positive")
            settings["improve_seconds"] = seconds
        if "seed" in options:
            try:
                settings["seed"] = int(options["seed"])
            except (TypeError, ValueError):
                raise OptionError(f"`seed` must be a whole number, not {options['seed']!r}") from None
        return settings

    # -------------------------------------------------------------------- write
    def check_output(self, path: str | os.PathLike[str]) -> None:
        """Refuse, before compiling, a file name whose suffix says neither binary nor text."""
        suffix = Path(path).suffix.lower()
        if suffix not in self.suffixes:
            raise OptionError(f"the cpsat target writes `.pb` (binary) or `.pbtxt` (text) files, "
                              f"not `{Path(path).suffix or Path(path).name}`")

    def write(self, result: object, destination: str | os.PathLike[str] | IO[Any]) -> None:
        """A path ending in ``.pb`` gets the binary proto, ``.pbtxt`` the text form; a text stream
        gets the text form, a binary stream the binary one."""
        cp = result.cp  # type: ignore[attr-defined]
        if isinstance(destination, str | os.PathLike):
            self.check_output(destination)
            data = self._export(cp, text=Path(destination).suffix.lower() == ".pbtxt")
            Path(destination).write_bytes(data)
        elif isinstance(destination, io.RawIOBase | io.BufferedIOBase):
            destination.write(self._export(cp, text=False))
        else:
            destination.write(self._export(cp, text=True).decode("utf-8"))

    @staticmethod
    def _export(cp, text: bool) -> bytes:
        """The model's bytes (CpModel.export_to_file writes text when the name ends in ``txt``)."""
        with tempfile.TemporaryDirectory(prefix="spdl-cpsat-") as tmp:
            path = os.path.join(tmp, "model.pbtxt" if text else "model.pb")
            if not cp.export_to_file(path):
                raise BackendError("OR-Tools could not export the model")
            with open(path, "rb") as handle:
                return handle.read()

    # ------------------------------------------------------------------ summary
    def summary(self, result: object) -> dict[str, Any]:
        """What was built: sizes, horizon, tick, the duration statistic and its rounding."""
        compiled: Any = result
        data = dict(compiled.summary())
        model = compiled.model
        state = model.state.robots
        data["robots"] = sum(1 for r in model.robots if state.get(r.name, ir.RobotState()).available)
        data["model"] = model.name
        data["objective"] = list(getattr(compiled, "criteria", model.objective))
        data["warm_start"] = compiled.warm.makespan if compiled.warm is not None else None
        return data

    def __repr__(self) -> str:
        return f"<spdl backend {self.name!r}>"
