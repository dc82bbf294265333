"""The registry of dispatching rules and policies: one name, one line, everywhere.

A *dispatching rule* (:mod:`spdl.scheduling.rules`) registered here is, with no other file touched,
a solve method (``spdl solve --method NAME``, through :class:`spdl.backends.DispatchMethod`), a
policy of the Gym environment (:func:`spdl.gym.policies.make_policy`), of ``spdl simulate`` and of
``spdl execute``, in their ``--help`` and choices. A rule is registered as ``"module:attr"`` naming a
class instantiated without arguments (its ``reset(seed)`` seeds it) and is imported only when looked
up, in the manner of sqlglot's dialects::

    register_rule("ect", "spdl.scheduling.rules:ECTRule", "a dispatcher: ...")

The *policies* the evaluation commands implement themselves (following a CP-SAT plan, replanning,
the exact MDP) are registered by name with flags saying what they need (:class:`PolicySpec`: a plan,
the MDP, which commit rules they run under), as CVXPY's solver registry says what a solver can do:
the commands read flags, never probe objects.

Third-party packages add rules through the entry-point group ``spdl.rules``::

    [project.entry-points."spdl.rules"]
    first = "my_package.rules:FirstRule"

read on first listing and registered lazily; one that cannot be used is skipped and said by
:func:`load_errors`. This module imports nothing of spdl: the dispatcher, the env and the commands
read it, and it names their rules only as strings (the import graph stays acyclic).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

ENTRY_POINT_GROUP = "spdl.rules"
#: the commit rules (the simulator's): robots committed when idle (the online view) or ahead, while busy
COMMITS = ("idle", "early")
#: the evaluation commands a policy may run in
COMMANDS = ("simulate", "execute")


@dataclass(frozen=True)
class PolicySpec:
    """A rule or policy by name, and what it is and needs (read by every command, instead of probing)."""

    name: str
    description: str
    #: a dispatching rule's class, ``"module:attr"`` (or the class itself); ``None`` for the commands' own policies
    where: str | type | None = None
    #: follows an offline CP-SAT plan (``replay``, ``replan``, ``cpsat``): replays it exactly unless told otherwise
    plan: bool = False
    #: re-solves the plan at deviations (``replan``)
    replans: bool = False
    #: the exact MDP's optimal policy (models small enough)
    mdp: bool = False
    #: the commit rules it runs under, its default first (a plan: ``early``, the plan replayed as planned)
    commits: tuple[str, ...] = COMMITS
    #: the evaluation commands that run it (``spdl simulate``, ``spdl execute``)
    commands: frozenset[str] = field(default_factory=lambda: frozenset(COMMANDS))

    @property
    def rule(self) -> bool:
        """A dispatching rule: also a solve method and an env policy."""
        return self.where is not None

    @property
    def commit(self) -> str:
        """The commit rule it runs under unless the user asks for another."""
        return self.commits[0]


@dataclass(frozen=True)
class LoadError:
    """A plugin from an entry-point group that could not be used (a rule here; :mod:`spdl.backends`'s
    subclass says backend)."""

    entry_point: str
    value: str
    reason: str
    kind: str = "rule"

    def __str__(self) -> str:
        return f"cannot load {self.kind} plugin `{self.entry_point}` ({self.value}): {self.reason}"


_specs: dict[str, PolicySpec] = {}
_classes: dict[str, type] = {}
_plugins_loaded = False
_load_errors: list[LoadError] = []


def _add(spec: PolicySpec, replace: bool) -> PolicySpec:
    if not spec.name or not spec.name.replace("_", "").replace("-", "").isalnum():
        raise ValueError(f"a rule or policy name is a word (letters, digits, - and _), not {spec.name!r}")
    if spec.name in _specs and not replace:
        raise ValueError(f"a rule or policy named `{spec.name}` is already registered")
    if not spec.commits or any(c not in COMMITS for c in spec.commits):
        raise ValueError(f"commit rules are {', '.join(COMMITS)}, not {spec.commits!r}")
    _specs[spec.name] = spec
    _classes.pop(spec.name, None)
    return spec


def register_rule(name: str, where: str | type, description: str, *, replace: bool = False) -> PolicySpec:
    """Register the dispatching rule ``where`` (``"module:attr"`` or a class) as ``name``, importing nothing
    until it is looked up: a solve method, an env policy and a policy of both evaluation commands."""
    return _add(PolicySpec(name, description, where=where), replace)


def register_policy(name: str, description: str, *, plan: bool = False, replans: bool = False, mdp: bool = False,
                    commits: tuple[str, ...] = COMMITS, commands: Iterable[str] = COMMANDS,
                    replace: bool = False) -> PolicySpec:
    """Register a policy the evaluation commands implement, with the flags saying what it needs."""
    wanted = frozenset(commands)
    if not wanted <= set(COMMANDS):
        raise ValueError(f"the evaluation commands are {', '.join(COMMANDS)}, not {sorted(wanted)}")
    return _add(PolicySpec(name, description, plan=plan, replans=replans, mdp=mdp, commits=tuple(commits),
                           commands=wanted), replace)


def unregister(name: str) -> None:
    """Forget the rule or policy ``name`` (a test's, a plugin's)."""
    _specs.pop(name, None)
    _classes.pop(name, None)


def load_plugins(entry_points: Callable[[], Any] | None = None, *, force: bool = False) -> list[LoadError]:
    """Register the rules of the ``spdl.rules`` entry points (once, lazily: each is imported when looked up)."""
    global _plugins_loaded
    if _plugins_loaded and not force:
        return list(_load_errors)
    _plugins_loaded = True
    try:
        if entry_points is None:
            from importlib import metadata

            found = list(metadata.entry_points(group=ENTRY_POINT_GROUP))
        else:
            found = list(entry_points())
    except Exception as error:  # a broken installation must not break the built-in rules
        _load_errors.append(LoadError("*", ENTRY_POINT_GROUP, f"{type(error).__name__}: {error}"))
        return list(_load_errors)
    for ep in sorted(found, key=lambda e: e.name):
        where = str(getattr(ep, "value", ""))
        if ep.name in _specs:
            _load_errors.append(LoadError(ep.name, where, f"a rule or policy named `{ep.name}` is already registered"))
            continue
        if ":" not in where:
            _load_errors.append(LoadError(ep.name, where, "an entry point names a rule class as `module:attr`"))
            continue
        try:
            register_rule(ep.name, where, f"a dispatching rule ({where})")
        except ValueError as error:
            _load_errors.append(LoadError(ep.name, where, str(error)))
    return list(_load_errors)


def load_errors() -> list[LoadError]:
    """Rule plugins that could not be registered or loaded."""
    return list(_load_errors)


# ------------------------------------------------------------------ lookups
def names(command: str | None = None) -> list[str]:
    """Every rule and policy in registration order; with ``command`` those that command runs."""
    load_plugins()
    return [n for n, s in _specs.items() if command is None or command in s.commands]


def rules() -> list[str]:
    """The dispatching rules (the solve methods and env policies they are), in registration order."""
    load_plugins()
    return [n for n, s in _specs.items() if s.rule]


def spec(name: str) -> PolicySpec:
    """What ``name`` is; :class:`KeyError` (with what there is) when nothing is registered so."""
    if name not in _specs:
        load_plugins()
    try:
        return _specs[name]
    except KeyError:
        raise KeyError(f"no rule or policy is called `{name}`; there are {', '.join(_specs)}") from None


def is_rule(name: str) -> bool:
    if name not in _specs:
        load_plugins()
    return name in _specs and _specs[name].rule


def rule_class(name: str) -> type:
    """The class of the rule ``name``, imported now if it was registered as ``"module:attr"``."""
    if name in _classes:
        return _classes[name]
    found = spec(name)
    if found.where is None:
        raise ValueError(f"`{name}` is not a dispatching rule; the rules are {', '.join(rules())}")
    if isinstance(found.where, str):
        module, _, attr = found.where.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as error:
            _load_errors.append(LoadError(name, found.where, f"{type(error).__name__}: {error}"))
            raise ValueError(f"the rule `{name}` cannot be loaded from {found.where}: {error}") from None
    else:
        cls = found.where
    missing = [a for a in ("reset", "choose") if not callable(getattr(cls, a, None))]
    if missing:
        raise ValueError(f"the rule `{name}` ({found.where}) is not a rule: it has no {', '.join(missing)}")
    _classes[name] = cls
    return cls  # type: ignore[no-any-return]


def make_rule(name: str, seed: int | None = None) -> Any:
    """A fresh rule ``name``, seeded (a :class:`spdl.scheduling.rules.Rule`)."""
    if not is_rule(name):
        raise ValueError(f"unknown dispatching rule {name!r}; use one of {', '.join(rules())}")
    rule = rule_class(name)()
    rule.name = name
    rule.reset(seed)
    return rule


def parse(items: str | Iterable[str] | None, command: str, default: str) -> list[str]:
    """``--policy`` values (repeated or comma-separated) as distinct names ``command`` runs, in the order given;
    :class:`ValueError` naming the choices for an unknown one."""
    given = [items] if isinstance(items, str) else list(items or [default])
    out: list[str] = []
    for item in given:
        for name in str(item).split(","):
            name = name.strip()
            if name not in names(command):
                raise ValueError(f"unknown policy `{name}`; use {', '.join(names(command))} "
                                 "(comma-separated or repeated)")
            if name not in out:
                out.append(name)
    return out


def commit_for(name: str, asked: str | None) -> str:
    """The commit rule ``name`` runs under: ``asked``, else its own; :class:`ValueError` if it cannot."""
    found = spec(name)
    if asked is None:
        return found.commit
    if asked not in found.commits:
        raise ValueError(f"the {name} policy runs only with commit {' or '.join(found.commits)}, not {asked}")
    return asked


def help_text(command: str) -> str:
    """``name: description`` of each policy ``command`` runs, for its argparse ``--help`` (``%`` doubled)."""
    return "; ".join(f"{n}: {spec(n).description}" for n in names(command)).replace("%", "%%")


# ------------------------------------------------------------------ the built-in rules and policies
# a rule: its module (the class) and this one line; it is then everywhere (docs/architecture.md, "adding a rule")
register_rule("greedy", "spdl.scheduling.rules:GreedyRule",
              "a dispatcher (the paper's greedy): the fastest possible assignment now, with no thought for later jobs")
register_rule("ect", "spdl.scheduling.rules:ECTRule",
              "a dispatcher: the ready job, plan and robots that complete earliest, travel and waiting included")
register_rule("random", "spdl.scheduling.rules:RandomRule",
              "a dispatcher: a random ready job, plan and robots (seeded)")
# the policies the evaluation commands implement
register_policy("cpsat", "CP-SAT on each project offline (full knowledge, mean durations), its schedule replayed",
                plan=True, commits=("early", "idle"), commands=("simulate",))
register_policy("replay", "the offline CP-SAT plan followed: its plans, robots and each robot's order",
                plan=True, commits=("early", "idle"), commands=("execute",))
register_policy("replan", "the CP-SAT plan, re-solved from a snapshot at each deviation",
                plan=True, replans=True, commits=("early", "idle"), commands=("execute",))
register_policy("mdp", "the exact MDP's optimal policy (models small enough)", mdp=True, commits=("idle",))
