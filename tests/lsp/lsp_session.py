"""Test helpers: a real LSP client (pygls's) talking to ``python -m spdl lsp`` over stdio.

Import after ``pytest.importorskip("pygls")``."""

from __future__ import annotations

import asyncio
import os
import sys
import time
from collections.abc import Awaitable, Callable
from pathlib import Path

from lsprotocol import types
from pygls import uris
from pygls.lsp.client import LanguageClient

ROOT = Path(__file__).resolve().parents[2]
#: seconds any one answer may take (generous: a loaded 2-core machine)
TIMEOUT = 20


def uri_of(path: Path | str) -> str:
    return uris.from_fs_path(str(path))


class Session:
    """One server process and the client that talks to it."""

    def __init__(self, client: LanguageClient):
        self.client = client
        self.published: dict[str, list[types.PublishDiagnosticsParams]] = {}
        #: uri → when each publication arrived (time.perf_counter)
        self.published_at: dict[str, list[float]] = {}
        self.arrived = asyncio.Event()
        self.capabilities: types.ServerCapabilities | None = None
        self.returncode: int | None = None
        self.stderr = b""
        self.versions: dict[str, int] = {}

    def on_publish(self, params: types.PublishDiagnosticsParams) -> None:
        self.published.setdefault(params.uri, []).append(params)
        self.published_at.setdefault(params.uri, []).append(time.perf_counter())
        self.arrived.set()

    def count(self, uri: str) -> int:
        return len(self.published.get(uri, []))

    async def next_diagnostics(self, uri: str, after: int, timeout: float = TIMEOUT) -> list[types.Diagnostic]:
        """The diagnostics of the first publication for ``uri`` after the ``after``-th one."""

        async def wait() -> None:
            while self.count(uri) <= after:
                self.arrived.clear()
                if self.count(uri) > after:
                    break
                await self.arrived.wait()

        await asyncio.wait_for(wait(), timeout)
        return list(self.published[uri][after].diagnostics)

    def latest(self, uri: str) -> list[types.Diagnostic] | None:
        got = self.published.get(uri)
        return list(got[-1].diagnostics) if got else None

    # documents ---------------------------------------------------------------
    async def open(self, path: Path | str, text: str | None = None) -> list[types.Diagnostic]:
        uri = uri_of(path)
        before = self.count(uri)
        self.send_open(path, text)
        return await self.next_diagnostics(uri, before)

    def send_open(self, path: Path | str, text: str | None = None) -> None:
        uri = uri_of(path)
        text = Path(path).read_text(encoding="utf-8") if text is None else text
        self.versions[uri] = 1
        self.client.text_document_did_open(
            types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(uri=uri, language_id="spd", version=1, text=text))
        )

    async def change(self, path: Path | str, text: str) -> list[types.Diagnostic]:
        uri = uri_of(path)
        before = self.count(uri)
        self.send_change(uri, text)
        return await self.next_diagnostics(uri, before)

    def send_change(self, uri: str, text: str) -> None:
        self.versions[uri] = self.versions.get(uri, 1) + 1
        self.client.text_document_did_change(
            types.DidChangeTextDocumentParams(
                text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=self.versions[uri]),
                content_changes=[types.TextDocumentContentChangeWholeDocument(text=text)],
            )
        )

    async def save(self, path: Path | str) -> list[types.Diagnostic]:
        uri = uri_of(path)
        before = self.count(uri)
        self.client.text_document_did_save(types.DidSaveTextDocumentParams(text_document=types.TextDocumentIdentifier(uri=uri)))
        return await self.next_diagnostics(uri, before)

    # requests -----------------------------------------------------------------
    @staticmethod
    def at(path, line: int, character: int) -> dict:
        return {"text_document": types.TextDocumentIdentifier(uri=uri_of(path)),
                "position": types.Position(line=line, character=character)}

    async def hover(self, path, line, character) -> types.Hover | None:
        return await asyncio.wait_for(self.client.text_document_hover_async(types.HoverParams(**self.at(path, line, character))), TIMEOUT)

    async def definition(self, path, line, character):
        return await asyncio.wait_for(
            self.client.text_document_definition_async(types.DefinitionParams(**self.at(path, line, character))), TIMEOUT)

    async def references(self, path, line, character, declaration: bool = True):
        params = types.ReferenceParams(**self.at(path, line, character),
                                       context=types.ReferenceContext(include_declaration=declaration))
        return await asyncio.wait_for(self.client.text_document_references_async(params), TIMEOUT)

    async def completion(self, path, line, character) -> list[types.CompletionItem]:
        result = await asyncio.wait_for(
            self.client.text_document_completion_async(types.CompletionParams(**self.at(path, line, character))), TIMEOUT)
        if result is None:
            return []
        return list(result.items if isinstance(result, types.CompletionList) else result)

    async def symbols(self, path) -> list[types.DocumentSymbol]:
        params = types.DocumentSymbolParams(text_document=types.TextDocumentIdentifier(uri=uri_of(path)))
        return list(await asyncio.wait_for(self.client.text_document_document_symbol_async(params), TIMEOUT) or [])

    async def formatting(self, path):
        params = types.DocumentFormattingParams(text_document=types.TextDocumentIdentifier(uri=uri_of(path)),
                                                options=types.FormattingOptions(tab_size=4, insert_spaces=True))
        return await asyncio.wait_for(self.client.text_document_formatting_async(params), TIMEOUT)

    async def prepare_rename(self, path, line, character):
        return await asyncio.wait_for(
            self.client.text_document_prepare_rename_async(types.PrepareRenameParams(**self.at(path, line, character))), TIMEOUT)

    async def rename(self, path, line, character, new_name: str) -> types.WorkspaceEdit | None:
        params = types.RenameParams(**self.at(path, line, character), new_name=new_name)
        return await asyncio.wait_for(self.client.text_document_rename_async(params), TIMEOUT)


CLIENT_CAPABILITIES = types.ClientCapabilities(
    general=types.GeneralClientCapabilities(position_encodings=[types.PositionEncodingKind.Utf16]),
    text_document=types.TextDocumentClientCapabilities(
        hover=types.HoverClientCapabilities(content_format=[types.MarkupKind.Markdown]),
        rename=types.RenameClientCapabilities(prepare_support=True),
        document_symbol=types.DocumentSymbolClientCapabilities(hierarchical_document_symbol_support=True),
        publish_diagnostics=types.PublishDiagnosticsClientCapabilities(related_information=True),
        synchronization=types.TextDocumentSyncClientCapabilities(did_save=True),
    ),
)


def run_lsp(scenario: Callable[[Session], Awaitable[None]], cwd: Path | None = None) -> Session:
    """Start ``python -m spdl lsp``, initialize, run ``scenario``, then shutdown and exit."""

    async def main() -> Session:
        client = LanguageClient("spdl-tests", "0")
        session = Session(client)

        @client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def on_publish(params: types.PublishDiagnosticsParams) -> None:
            session.on_publish(params)

        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        await client.start_io(sys.executable, "-m", "spdl", "lsp", cwd=str(cwd or ROOT), env=env)
        process = client._server
        assert process is not None and process.stderr is not None
        drain = asyncio.create_task(process.stderr.read())  # a full pipe would block the server
        try:
            result = await asyncio.wait_for(
                client.initialize_async(types.InitializeParams(capabilities=CLIENT_CAPABILITIES, process_id=os.getpid(),
                                                               root_uri=uri_of(cwd or ROOT))), TIMEOUT)
            session.capabilities = result.capabilities
            client.initialized(types.InitializedParams())
            await scenario(session)
            await asyncio.wait_for(client.shutdown_async(None), TIMEOUT)
            client.exit(None)
            session.returncode = await asyncio.wait_for(process.wait(), TIMEOUT)
            await asyncio.wait_for(client.stop(), TIMEOUT)
        finally:
            if process.returncode is None:
                process.kill()
                await process.wait()
            session.stderr = await asyncio.wait_for(drain, TIMEOUT)
        return session

    return asyncio.run(main())


def lsp_range(r: types.Range) -> tuple[int, int, int, int]:
    return (r.start.line, r.start.character, r.end.line, r.end.character)


def apply_edits(text: str, edits: list[types.TextEdit]) -> str:
    """Apply LSP edits (UTF-16 positions) to ``text``."""
    from spdl.lsp.positions import LineTable

    table = LineTable(text)
    spans = sorted(((table.position_offset(e.range.start), table.position_offset(e.range.end), e.new_text) for e in edits),
                   reverse=True)
    for start, end, new in spans:
        text = text[:start] + new + text[end:]
    return text
