"""The ``gym`` target: ``spdl compile FILE --target gym`` builds the environment and describes it.

It checks that the model compiles to an :class:`spdl.gym.AssemblyEnv` (every job,
or every template of the scenario, can be staffed) and prints the observation and
action spaces; ``-o spaces.json`` writes the description as JSON (``.txt``: as text).
Options (``-O KEY=VALUE``) are the environment's keyword arguments: ``jobs``,
``scenario``, ``query``, ``observation``, ``reward``, ``distances``, ``projections``,
``visible``, ``durations``, ``max_options``, ``travel``.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import IO, Any

from spdl import ir

TRUE = ("1", "true", "yes", "on")
FALSE = ("0", "false", "no", "off")


class GymBackend:
    name = "gym"
    description = "a Gymnasium environment (spdl/Assembly-v0): checks the model compiles and describes its spaces"
    suffixes = (".json", ".txt")

    options = {
        "jobs": "auto (default), model or scenario",
        "scenario": "the scenario to sample (default: the first)",
        "query": "step (default) or event",
        "observation": "dict (default) or flat",
        "reward": "base (default), expanded, makespan or sparse",
        "distances": "robot-to-job distances in the observation (default true)",
        "projections": "projected completion per option in the observation (default false)",
        "visible": "the visible window (default: the scenario's, or every job)",
        "durations": "sample (default), mean or p1 .. p99",
        "max_options": "options per visible job in the action space (default 32)",
        "travel": "whether robots travel (default: the scenario's travel, else true)",
    }

    def compile(self, model: ir.Model, options: dict[str, Any] | None = None):
        from spdl.backends.base import BackendError, OptionError

        kwargs = self._options(dict(options or {}), OptionError)
        try:
            import warnings

            from spdl.gym.env import AssemblyEnv

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                env = AssemblyEnv(model, **kwargs)
            env.compile_warnings = [str(w.message) for w in caught]  # type: ignore[attr-defined]
        except ImportError as error:  # pragma: no cover - gymnasium is a dependency
            raise BackendError(f"the gym target needs gymnasium (pip install gymnasium): {error}") from None
        except ValueError as error:
            raise OptionError(str(error)) from None
        return env

    def _options(self, options: dict[str, Any], OptionError) -> dict[str, Any]:
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise OptionError(f"the gym target has no option {', '.join(f'`{u}`' for u in unknown)}; "
                              f"options: {', '.join(self.options)}")
        out: dict[str, Any] = {}
        for key, value in options.items():
            text = str(value).strip()
            if key in ("distances", "projections", "travel"):
                if text.lower() not in TRUE + FALSE:
                    raise OptionError(f"`{key}` is true or false, not {value!r}")
                out[key] = text.lower() in TRUE
            elif key in ("visible", "max_options"):
                try:
                    out[key] = int(text)
                except ValueError:
                    raise OptionError(f"`{key}` must be a whole number, not {value!r}") from None
            else:
                out[key] = text
        return out

    # ------------------------------------------------------------------ description
    def describe(self, env) -> dict[str, Any]:
        obs = env.observation_space
        if hasattr(obs, "spaces"):
            observation = {k: {"shape": list(s.shape), "low": 0.0, "high": 1.0} for k, s in obs.spaces.items()}
        else:
            observation = {"flat": {"shape": list(obs.shape), "low": 0.0, "high": 1.0}}
        return {
            "env_id": "spdl/Assembly-v0",
            "model": env.model.name,
            "jobs": env.jobs_source,
            "scenario": env.scenario.name if env.scenario is not None else None,
            "job_count": env.n_jobs,
            "robots": [r.name for r in env.model.robots],
            "job_types": list(env.types),
            "visible": env.visible,
            "options_per_slot": env.options_per_slot,
            "options_capped": env.options_capped,
            "query": env.query,
            "reward": env.reward_kind if isinstance(env.reward_kind, str) else "callable",
            "durations": env.durations,
            "deterministic": env.sim.deterministic,
            "travel": env.travel,
            "tick": env.sim.tick,
            "time_unit": env.model.units.time,
            "time_scale": env.time_scale,
            "observation_space": str(obs),
            "observation": observation,
            "action_space": str(env.action_space),
            "actions": {"count": env.n_actions, "wait": env.wait_action,
                        "meaning": f"a < {env.wait_action}: visible slot a // {env.options_per_slot}, "
                                   f"option a % {env.options_per_slot}; {env.wait_action}: wait"},
            "warnings": list(getattr(env, "compile_warnings", [])),
        }

    def text(self, env) -> str:
        d = self.describe(env)
        unit = d["time_unit"]
        lines = [f"gym environment of {d['model'] or 'the model'} (spdl/Assembly-v0)"]
        source = f"scenario `{d['scenario']}`, {d['job_count']} jobs per project" if d["scenario"] else f"{d['job_count']} model jobs"
        lines.append(f"  jobs          {source}; {d['visible']} visible")
        lines.append(f"  robots        {', '.join(d['robots'])}")
        lines.append(f"  job types     {', '.join(d['job_types'])}")
        lines.append(f"  query         {d['query']}; reward {d['reward']}")
        kind = "the model is deterministic" if d["deterministic"] else "stochastic"
        lines.append(f"  durations     {d['durations']} ({kind}); tick {d['tick']:g} {unit}; travel {'on' if d['travel'] else 'off'}")
        lines.append(f"  observation   {d['observation_space']}")
        for key, spec in d["observation"].items():
            lines.append(f"    {key:<12}{tuple(spec['shape'])} in [0, 1]")
        capped = " (capped)" if d["options_capped"] else ""
        lines.append(f"  action        {d['action_space']}: {d['visible']} slots x {d['options_per_slot']} options{capped} + wait (action {d['actions']['wait']})")
        for w in d["warnings"]:
            lines.append(f"  warning: {w}")
        return "\n".join(lines) + "\n"

    def check_output(self, path: str | os.PathLike[str]) -> None:
        from spdl.backends.base import OptionError

        if Path(path).suffix.lower() not in self.suffixes:
            raise OptionError(f"the gym target writes a `.json` or `.txt` description, not `{Path(path).suffix or Path(path).name}`")

    def write(self, result: object, destination: str | os.PathLike[str] | IO[Any]) -> None:
        if isinstance(destination, str | os.PathLike):
            self.check_output(destination)
            if Path(destination).suffix.lower() == ".json":
                data = json.dumps(self.describe(result), indent=2) + "\n"
            else:
                data = self.text(result)
            Path(destination).write_text(data, encoding="utf-8")
        elif isinstance(destination, io.RawIOBase | io.BufferedIOBase):
            destination.write(self.text(result).encode("utf-8"))
        else:
            destination.write(self.text(result))

    def __repr__(self) -> str:
        return f"<spdl backend {self.name!r}>"
