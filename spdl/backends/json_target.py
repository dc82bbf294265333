"""The ``json`` target: the IR itself, as JSON (its schema: ``spdl schema``)."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from spdl import ir
from spdl.backends.base import BackendOptions, TextBackend


class JsonOptions(BackendOptions):
    indent: int = Field(2, ge=0, description="spaces per indentation level (default 2; 0: one line)")


class JsonBackend(TextBackend):
    name = "json"
    description = "the checked model as JSON (the IR; its schema is `spdl schema`)"
    suffixes = (".json",)
    Options = JsonOptions

    def compile(self, model: ir.Model, options: Any = None) -> str:
        settings: JsonOptions = self.parse_options(options)
        return model.model_dump_json(indent=settings.indent or None)
