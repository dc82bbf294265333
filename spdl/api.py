"""The Python API: text or files in, a model or diagnostics out; and every command as a function.

``spdl check``, ``compile``, ``solve``, ``verify``, ``simulate`` and ``mdp`` are
:func:`check`, :func:`compile`, :func:`solve`, :func:`verify`, :func:`simulate`
and :func:`mdp` here; the CLI only parses arguments and prints.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from spdl import ir
from spdl.diagnostics import Diagnostic, SpdlError

# the front end lives below the backends (spdl.lang.pipeline); these names stay the API's
from spdl.lang.pipeline import Compilation, check, compile_source, load, loads, validate

if TYPE_CHECKING:
    from spdl.cpsat import Progress


# ------------------------------------------------------------ every command as a function
# The faces (spdl/cli, spdl/lsp) call these; heavy imports (ortools, gymnasium, scipy) stay inside them.

class ArgumentError(ValueError):
    """An argument of an API function is not one it accepts (the CLI reports it as a usage error)."""


class StateError(SpdlError):
    """The snapshot (``state=``) cannot be read or does not fit the model."""


class InvalidScheduleError(RuntimeError):
    """A method returned a schedule the independent checker rejects: a bug in that method."""

    def __init__(self, method: str, violations: list):
        self.method = method
        self.violations = list(violations)
        super().__init__(f"the {method} schedule fails verification: " + "; ".join(str(v) for v in violations))


#: diagnostics listed per invalid JSON file (the rest are counted)
MAX_FIELD_ERRORS = 10


def _as_model(model: ir.Model | str | os.PathLike[str]) -> ir.Model:
    """A model, or the path of a ``.spd`` file loaded (raising :class:`SpdlError` for its errors)."""
    return model if isinstance(model, ir.Model) else load(model)


def parse_json(text: str, name: str, cls, code: str, what: str):
    """``text`` (JSON) as the pydantic model ``cls``; :class:`SpdlError` with one ``code``
    diagnostic saying what is wrong (the span for bad JSON, a note per wrong field). The one strict
    reader (:func:`spdl.semantics.documents.parse_document`): duplicate keys, huge numbers and deep
    nesting are refused there, never raised."""
    from spdl.semantics.documents import parse_document

    value, diagnostics = parse_document(text, cls, code, what, name)
    if value is None:
        raise SpdlError(diagnostics)
    return value


def _validation_diagnostic(error, name: str, code: str, what: str) -> Diagnostic:
    """A pydantic ValidationError as one readable diagnostic: a note per wrong field."""
    import json

    problems = error.errors(include_url=False)
    notes = []
    for problem in problems[:MAX_FIELD_ERRORS]:
        where = _json_path(problem.get("loc", ()))
        message = problem.get("msg", "invalid")
        if problem.get("type") == "extra_forbidden":
            message = "unknown field"
        elif problem.get("type") != "missing" and "input" in problem:
            shown = json.dumps(problem["input"], ensure_ascii=False, default=str)
            message += f" (found {shown if len(shown) <= 40 else shown[:37] + '...'})"
        notes.append(f"{where}: {message}")
    if len(problems) > MAX_FIELD_ERRORS:
        notes.append(f"... and {len(problems) - MAX_FIELD_ERRORS} more")
    count = f"{len(problems)} problem{'s' if len(problems) != 1 else ''}"
    return Diagnostic(code, f"{what} {name} is invalid ({count})", notes=notes,
                      help="the format is documented in docs/backends/cpsat.md")


def _json_path(loc) -> str:
    path = ""
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    return path or "the file"


def parse_snapshot(text: str, name: str = "<snapshot>"):
    """A snapshot (JSON text) as :class:`~spdl.semantics.snapshot.Snapshot`; :class:`StateError` (E701) if invalid."""
    from spdl.semantics.snapshot import Snapshot

    try:
        return parse_json(text, name, Snapshot, "E701", "snapshot")
    except SpdlError as error:
        raise StateError(error.diagnostics) from None


def parse_schedule(text: str, name: str = "<schedule>"):
    """A schedule (JSON text, as ``spdl solve -o`` writes) as :class:`~spdl.scheduling.schedule.Schedule`;
    :class:`SpdlError` (E702) if it is not one, or has an unusable tick, statistic or time."""
    import json
    import math
    import re

    from spdl.scheduling.schedule import Schedule

    schedule = parse_json(text, name, Schedule, "E702", "schedule")
    problems = []
    if not (math.isfinite(schedule.tick) and schedule.tick > 0):
        problems.append(f"tick: must be a positive number (found {schedule.tick:g})")
    if not re.fullmatch(r"mean|p(\d{1,2}(\.\d+)?)", schedule.duration) or schedule.duration == "p0":
        problems.append(f"duration: must be `mean` or a percentile such as `p90` (found {json.dumps(schedule.duration)})")
    for i, job in enumerate(schedule.jobs):
        if not (math.isfinite(job.start) and math.isfinite(job.end)):
            problems.append(f"jobs[{i}]: start and end must be finite numbers")
    if problems:
        raise SpdlError([Diagnostic("E702", f"schedule {name} is invalid ({len(problems)} problem"
                                            f"{'s' * (len(problems) != 1)})",
                                    notes=problems, help="the format is documented in docs/backends/cpsat.md")])
    return schedule


def _read_text(path: str | os.PathLike[str], code: str, what: str, error: type[SpdlError] = SpdlError) -> str:
    try:
        return Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error([Diagnostic(code, f"cannot read {what} {path}: file not found")]) from None
    except (OSError, UnicodeDecodeError) as failure:
        raise error([Diagnostic(code, f"cannot read {what} {path}: {failure}")]) from None


def apply_state(model: ir.Model, state) -> tuple[ir.Model, object]:
    """``model`` after the snapshot ``state`` (a Snapshot, a dict, or a JSON file's path):
    ``(model, snapshot)``; :class:`StateError` when it cannot be read or does not fit."""
    from spdl.semantics.snapshot import Snapshot, apply_snapshot

    if isinstance(state, Snapshot):
        snapshot = state
    elif isinstance(state, dict):
        from pydantic import ValidationError

        try:
            snapshot = Snapshot.model_validate(state)
        except ValidationError as failure:
            raise StateError([_validation_diagnostic(failure, "<snapshot>", "E701", "snapshot")]) from None
    else:
        snapshot = parse_snapshot(_read_text(state, "E701", "snapshot", StateError), str(state))
    try:
        return apply_snapshot(model, snapshot), snapshot
    except SpdlError as failure:
        raise StateError(failure.diagnostics) from None


def _no_jobs_but_a_scenario(model: ir.Model) -> SpdlError:
    names = ", ".join(f"`{s.name}`" for s in model.scenarios)
    return SpdlError([Diagnostic(
        "E606", f"the model has no jobs to schedule, only the scenario {names} (a stream of sampled projects)",
        model.span_of("scenario", model.scenarios[0].name),
        notes=["`spdl solve` schedules a model's own jobs; a scenario describes projects to sample"],
        help="sample projects and solve each: `spdl simulate FILE --policy cpsat` (CP-SAT on sampled projects), "
             "or in Python `project = spdl.semantics.scenario.sample_project(model, seed=0)` then "
             "`spdl.solve(project)` (`spdl.dumps(project)` writes it as .spd)")])


def solve(model: ir.Model | str | os.PathLike[str], method: str = "cpsat", *, time_limit: float = 10,
          workers: int = 2, seed: int = 0, duration: str = "mean", objective: list[str] | str | None = None,
          state=None, on_solution: Callable[[float, float], None] | None = None,
          on_progress: Callable[[Progress], None] | None = None):
    """A verified :class:`~spdl.scheduling.schedule.Schedule` of ``model`` by a registered solve method
    (``cpsat``, ``greedy``, ``ect``, ``random``, or a plugin's), after the snapshot ``state`` if given.

    ``on_solution(seconds, value)`` is called for each improving schedule; ``on_progress(progress)`` with a
    :class:`~spdl.cpsat.Progress` (elapsed, objective, bound, gap, phase) on every improvement, bound
    and phase change, by the methods that report them (``cpsat``).

    Raises :class:`SpdlError` when the model cannot be scheduled (the diagnostics say why),
    :class:`StateError` for a bad snapshot, :class:`ArgumentError` for bad arguments."""
    from spdl import backends

    try:
        solver = backends.get_method(method)
        settings = backends.solve_options(solver, {"time_limit": time_limit, "workers": workers, "seed": seed,
                                                   "duration": duration, "objective": objective,
                                                   "on_solution": on_solution, "on_progress": on_progress})
    except (backends.UnknownBackendError, backends.OptionError) as error:
        raise ArgumentError(str(error)) from None
    model = _as_model(model)
    snapshot = None
    if state is not None:
        model, snapshot = apply_state(model, state)
    if not model.jobs and model.scenarios:
        raise _no_jobs_but_a_scenario(model)
    schedule = solver.solve(model, settings)
    if snapshot is not None and not schedule.snapshot_time:
        schedule = schedule.model_copy(update={"snapshot_time": snapshot.time})  # type: ignore[attr-defined]
    violations = verify(model, schedule)
    if violations and getattr(solver, "heuristic", False) and all(v.rule == "deadline" for v in violations):
        raise SpdlError([Diagnostic("E601", f"the {method} schedule misses a deadline: {v.message}",
                                    model.span_of("job", v.jobs[0], "deadline") or model.span_of("job", v.jobs[0]),
                                    help="the dispatchers ignore deadlines; try the cpsat method (`--method cpsat`)")
                         for v in violations])
    if violations:
        raise InvalidScheduleError(schedule.method or method, violations)
    return schedule


def verify(model: ir.Model | str | os.PathLike[str], schedule, *, state=None) -> list:
    """Every rule ``schedule`` (a Schedule, or a JSON file's path) breaks in ``model``
    (after the snapshot ``state``): a list of :class:`~spdl.scheduling.verify.Violation`, empty when valid."""
    from spdl.scheduling.schedule import Schedule
    from spdl.scheduling.verify import verify as check_schedule

    model = _as_model(model)
    if state is not None:
        model, _ = apply_state(model, state)
    if not isinstance(schedule, Schedule):
        schedule = parse_schedule(_read_text(schedule, "E702", "schedule"), str(schedule))
    return check_schedule(model, schedule)


def simulate(model: ir.Model | str | os.PathLike[str], policies=("random", "greedy", "ect"), episodes: int = 100,
             seed: int = 0, *, query: str = "event", jobs: str = "auto", scenario: str | None = None,
             durations: str = "sample", time_limit: float = 10.0, progress: Callable[[str], None] | None = None,
             workers: int = 1, ray: str | None = None):
    """Makespan statistics of each policy over ``episodes`` episodes in the Gymnasium environment:
    a list of :class:`spdl.gym.simulate.Stats` (policies: ``random``, ``greedy``, ``ect``, ``cpsat``, ``mdp``),
    on ``workers`` local processes or on Ray (``ray``): the same results either way."""
    from spdl import backends

    gym = backends.get("gym")  # the Gymnasium backend runs episodes; Gymnasium loads only now
    known = tuple(getattr(gym, "policies", ()))
    names: list[str] = []
    for item in [policies] if isinstance(policies, str) else policies:
        for name in item.split(","):
            name = name.strip()
            if name not in known:
                raise ArgumentError(f"unknown policy `{name}`; use {', '.join(known)} (comma-separated or repeated)")
            if name not in names:
                names.append(name)
    if not isinstance(episodes, int) or episodes < 1:
        raise ArgumentError(f"episodes must be a whole number of at least 1, not {episodes!r}")
    model = _as_model(model)
    try:
        return gym.simulate(model, names, episodes, seed, query=query, jobs=jobs,  # type: ignore[attr-defined]
                            scenario=scenario, durations=durations, time_limit=time_limit, progress=progress,
                            workers=workers, ray=ray)
    except backends.OptionError as error:
        raise ArgumentError(str(error)) from None


@dataclass
class MdpResult:
    """The solved exact MDP of a model: the MDP, its solution, the optimal policy, and their summary."""

    mdp: object
    solution: object
    policy: object
    #: what ``spdl mdp`` prints: sizes, value, times, the first decisions (JSON-ready)
    summary: dict
    #: the files an export wrote
    written: list[str]


def mdp(model: ir.Model | str | os.PathLike[str], *, state=None, max_states: int | None = None,
        tick: float | None = None, commit: str = "early", restarts: str = "fold", advance: str = "event",
        tail: float = 1e-9, tolerance: float = 1e-10, force: bool = False, export: str | os.PathLike[str] | None = None,
        progress: bool | None = None) -> MdpResult:
    """Build the exact MDP of ``model`` (after ``state``), solve it, and optionally ``export`` it
    (``.drn`` Storm, ``.tra`` PRISM, ``.npz`` numpy). Raises :class:`spdl.mdp.MdpError` when it cannot be
    modelled or is too large, :class:`ArgumentError` for bad options."""
    from spdl.mdp.build import MAX_STATES, MdpError, MdpOptions, build
    from spdl.mdp.policy import MdpPolicy
    from spdl.mdp.solve import solve as solve_mdp

    if export is not None and Path(export).suffix.lower() not in (".drn", ".tra", ".npz"):
        raise ArgumentError(f"the MDP is exported as a .drn, .tra or .npz file, not `{Path(export).suffix or export}`")
    options = MdpOptions(max_states=MAX_STATES if max_states is None else max_states, tick=tick, commit=commit,
                         restarts=restarts, advance=advance, tail=tail, progress=progress)
    try:
        options.check()
    except MdpError as error:
        raise ArgumentError(str(error)) from None
    model = _as_model(model)
    if state is not None:
        model, _ = apply_state(model, state)
    built = build(model, options, force=force)
    solution = solve_mdp(built, tolerance)
    policy = MdpPolicy(built, solution)
    written: list[str] = []
    if export is not None:
        from spdl.mdp.export import write

        written = list(write(built, export, solution) or [])
    data = _mdp_summary(built, solution, policy)
    if written:
        data["written"] = written
    return MdpResult(built, solution, policy, data, written)


def _mdp_summary(mdp, solution, policy) -> dict:
    p = mdp.problem
    return {
        "model": p.model.name,
        "states": mdp.n_states,
        "choices": mdp.n_choices,
        "transitions": mdp.n_transitions,
        "value": solution.value(mdp.init),
        "time_unit": p.unit,
        "tick": p.tick,
        "policy": policy.decisions_by_job(),
        "method": solution.method,
        "iterations": solution.iterations,
        "residual": solution.residual,
        "tolerance": solution.tolerance,
        "build_seconds": round(mdp.build_seconds, 6),
        "solve_seconds": round(solution.seconds, 6),
        "estimate": mdp.estimate.states,
        "cyclic": solution.method != "backward induction",
        "options": {"commit": p.options.commit, "restarts": p.options.restarts, "advance": p.options.advance,
                    "tail": p.options.tail},
        "notes": list(p.notes),
    }


def compile(model: ir.Model | str | os.PathLike[str], target: str = "json", options=None):  # noqa: A001
    """``model`` compiled by the registered target ``target`` with ``options`` (a mapping,
    ``KEY=VALUE`` strings, or the target's ``Options``); the target's result (``backend.write`` writes it).

    Raises :class:`spdl.backends.UnknownBackendError`, :class:`spdl.backends.OptionError`,
    :class:`spdl.backends.BackendError`, or :class:`SpdlError` for what the target refuses in the model."""
    from spdl import backends

    backend = backends.get(target)
    settings = backends.parse_options(backend, options)
    model = _as_model(model)
    refused = backends.accepts(backend, model)
    if any(d.is_error for d in refused):
        raise SpdlError(refused)
    return backend.compile(model, settings)


def schema(kind: str = "model") -> dict:
    """The JSON Schema of the IR (``model``, the json target), a ``schedule`` or a ``snapshot``."""
    if kind == "model":
        return ir.Model.model_json_schema()
    if kind == "schedule":
        from spdl.scheduling.schedule import Schedule

        return Schedule.model_json_schema()
    if kind == "snapshot":
        from spdl.semantics.snapshot import Snapshot

        return Snapshot.model_json_schema()
    raise ArgumentError(f"a schema is of `model`, `schedule` or `snapshot`, not `{kind}`")


__all__ = [
    "MAX_FIELD_ERRORS",
    "ArgumentError",
    "Compilation",
    "InvalidScheduleError",
    "MdpResult",
    "StateError",
    "apply_state",
    "check",
    "compile",
    "compile_source",
    "load",
    "loads",
    "mdp",
    "parse_json",
    "parse_schedule",
    "parse_snapshot",
    "schema",
    "simulate",
    "solve",
    "validate",
    "verify",
]
