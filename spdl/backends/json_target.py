"""The ``json`` target: the IR itself, as JSON (its schema: ``spdl schema``)."""

from __future__ import annotations

from typing import Any

from spdl import ir
from spdl.backends.base import OptionError, TextBackend


class JsonBackend(TextBackend):
    name = "json"
    description = "the checked model as JSON (the IR; its schema is `spdl schema`)"
    suffixes = (".json",)

    #: option → what it does
    options = {"indent": "spaces per indentation level (default 2; 0: one line)"}

    def compile(self, model: ir.Model, options: dict[str, Any] | None = None) -> str:
        options = dict(options or {})
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise OptionError(f"the json target has no option {', '.join(f'`{u}`' for u in unknown)}; "
                              f"options: {', '.join(self.options)}")
        indent = options.get("indent", 2)
        try:
            indent = int(indent)
        except (TypeError, ValueError):
            raise OptionError(f"`indent` must be a whole number, not {indent!r}") from None
        if indent < 0:
            raise OptionError("`indent` must not be negative")
        return model.model_dump_json(indent=indent or None)
