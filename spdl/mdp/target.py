"""The ``mdp`` compile target: ``spdl compile FILE --target mdp -o out.drn|out.tra|out.npz``.

``.drn`` is Storm's explicit format, ``.tra`` PRISM's explicit files (with
``.sta``, ``.lab``, ``.srew``, ``.trew`` beside it), ``.npz`` the numpy arrays;
without ``-o`` the DRN text goes to standard output. scipy is imported only when
a model is compiled.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO, Any

from spdl import ir


class MdpBackend:
    name = "mdp"
    description = "the explicit MDP (minimum expected makespan): Storm .drn, PRISM explicit .tra (+ .sta .lab .srew .trew), numpy .npz"
    suffixes = (".drn", ".tra", ".npz")

    options = {
        "max_states": "refuse beyond this many states (default 2000000)",
        "tick": "the tick in model time units (default: the model's)",
        "commit": "early (default: robots may be committed ahead of a job's predecessors) or ready",
        "restarts": "fold (default: restarts folded into durations, acyclic) or loop (restarts as cycles)",
        "advance": "event (default: jump to the next tick where something can happen) or tick",
        "tail": "probability mass cut from each duration's tails (default 1e-9)",
        "force": "build even when the size estimate exceeds max_states (stopping there), true or false",
    }

    def _settings(self, options: dict[str, Any]):
        from spdl.backends.base import OptionError
        from spdl.mdp.build import MdpOptions

        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise OptionError(f"the mdp target has no option {', '.join(f'`{u}`' for u in unknown)}; "
                              f"options: {', '.join(self.options)}")
        settings: dict[str, Any] = {}
        try:
            if "max_states" in options:
                settings["max_states"] = int(options["max_states"])
            if "tick" in options:
                settings["tick"] = float(options["tick"])
            if "tail" in options:
                settings["tail"] = float(options["tail"])
        except (TypeError, ValueError):
            raise OptionError("`max_states` is a whole number; `tick` and `tail` are numbers") from None
        for key in ("commit", "restarts", "advance"):
            if key in options:
                settings[key] = str(options[key])
        force = str(options.get("force", "false")).strip().lower()
        if force not in ("1", "true", "yes", "on", "0", "false", "no", "off"):
            raise OptionError(f"`force` is true or false, not {options['force']!r}")
        opts = MdpOptions(**settings, progress=None)
        try:
            opts.check()
        except Exception as error:
            raise OptionError(str(error)) from None
        return opts, force in ("1", "true", "yes", "on")

    def compile(self, model: ir.Model, options: dict[str, Any] | None = None):
        """The built :class:`spdl.mdp.build.Mdp`."""
        from spdl.backends.base import BackendError
        from spdl.mdp.build import MdpError, build

        opts, force = self._settings(dict(options or {}))
        try:
            return build(model, opts, force=force)
        except MdpError as error:
            raise BackendError(str(error)) from None

    def check_output(self, path: str | os.PathLike[str]) -> None:
        from spdl.backends.base import OptionError

        if Path(path).suffix.lower() not in self.suffixes:
            raise OptionError(f"the mdp target writes .drn (Storm), .tra (PRISM explicit files) or .npz (numpy), "
                              f"not `{Path(path).suffix or Path(path).name}`")

    def write(self, result: object, destination: str | os.PathLike[str] | IO[Any]) -> None:
        from spdl.mdp.export import write

        if isinstance(destination, str | os.PathLike):
            self.check_output(destination)
        write(result, destination)  # type: ignore[arg-type]

    def __repr__(self) -> str:
        return f"<spdl backend {self.name!r}>"
