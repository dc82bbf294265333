"""``spdl lsp``: the language server over stdio (needs the ``lsp`` extra)."""

from __future__ import annotations

from spdl.cli.common import UsageError


def cmd_lsp(args) -> int:
    try:
        from spdl.lsp.server import main as serve
    except ImportError as error:
        raise UsageError(f"the language server needs pygls and lsprotocol ({error}); "
                         "install them with: pip install 'spdl[lsp]'") from None
    return serve()


def add_commands(command) -> None:
    p = command("lsp", cmd_lsp, "run the language server (for editors)",
                "Run the spdl language server over standard input and output (LSP), for editors: "
                "diagnostics, hover, definition, references, completion, outline, formatting and rename. "
                "Needs the `lsp` extra: pip install 'spdl[lsp]'. See docs/editors.md.", model=False)
    p.add_argument("--stdio", action="store_true", help="accepted for clients that pass it; stdio is the only transport")
