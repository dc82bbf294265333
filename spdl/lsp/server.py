"""The language server (``spdl lsp``): pygls over stdio.

Handlers are thin: they convert positions, ask the :class:`~spdl.lsp.project.Project`
for the analysis of the document and call the feature functions.

Checks run off the message loop, so that hover, completion and the rest answer
while a big model compiles. An open, save or close schedules a check at once,
a change :data:`DEBOUNCE` seconds after the last one. One root compiles at a
time, in a worker thread; a newer version of what it reads *supersedes* it: the
check is cancelled (an exception raised in the worker thread) and its result,
should it still arrive, is dropped, so diagnostics are never published for an
older version than the one the editor holds. Diagnostics are published for every
file of the model compiled (an open include gets its own); a file whose
diagnostics went away gets an empty list. After publishing, the worker builds
the caches the features read; until that is done, requests answer from the
previous analysis (or, when there is none, wait for them).

Read-only requests (hover, definition, references, highlights, completion)
answer at once from the latest checked analysis, which may be a few keystrokes
old; those whose answer the editor applies or keeps (rename, prepare rename,
document symbols) first wait for the check of the current text. Formatting runs
in a thread of its own.

The stdio reader is :class:`~spdl.lsp.framing.FrameReader`: a frame with a
wrong ``Content-Length``, a malformed header, a body over 64 MiB or one that is
not JSON is logged to standard error and dropped, and reading resumes at the
next header.

Every request is answered. pygls turns a message into lsprotocol types inside
``json.loads`` (an ``object_hook``), so a request whose parameters fail
validation (a position line of -1) raises before its id is known and gets no
answer: the client waits for ever. :meth:`SpdlLanguageServer._dispatch`
therefore parses the JSON first and converts it itself: a request that does
not convert gets InvalidParams (-32602), one that is no JSON-RPC request
(no ``"jsonrpc": "2.0"``, a method or id of the wrong type) InvalidRequest
(-32600), each logged as one line. A request the server refuses (a bad rename)
is logged as one line too (:class:`_OneLineRefusals`), not as a traceback.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import gc
import json
import logging
import os
import sys
import threading
from collections.abc import Callable
from typing import Any, BinaryIO, TypeVar

import cattrs
import cattrs.v
from lsprotocol import types
from pygls.exceptions import JsonRpcException
from pygls.lsp.server import LanguageServer
from pygls.protocol import JsonRPCNotification, JsonRPCRequestMessage, default_converter

from spdl import __version__
from spdl.lsp import completion, features, hover
from spdl.lsp.framing import FrameReader
from spdl.lsp.positions import LineTable, encoding_name
from spdl.lsp.project import Analysis, Job, Project, oversized, uri_to_path

logger = logging.getLogger(__name__)

#: LSP's RequestFailed: the request was valid but the server refuses it (a bad rename)
REQUEST_FAILED = -32803
#: JSON-RPC's InvalidRequest: no JSON-RPC 2.0 request (or one after ``shutdown``)
INVALID_REQUEST = -32600
#: JSON-RPC's InvalidParams: the parameters do not fit the method's types (a line of -1)
INVALID_PARAMS = -32602
#: characters of a refusal's message at most (a client may send a megabyte of bad parameters)
MAX_REFUSAL = 400
#: seconds after the last change before a check starts (typing does not start one per key)
DEBOUNCE = 0.25
#: seconds a request that needs the current text's analysis waits for it, at most
SETTLE_TIMEOUT = 60.0
#: bytes read from standard input at a time
READ_SIZE = 65536

T = TypeVar("T")


class CheckCancelled(BaseException):
    """Raised inside a worker thread whose check was superseded (a BaseException: no
    ``except Exception`` of the front end swallows it)."""


def _raise_in_thread(thread_id: int, exc: type[BaseException] | None) -> None:
    """Arm (or with ``None`` disarm) an exception in another thread, raised at its next bytecode."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), ctypes.py_object(exc) if exc else None)


def _resolve(future: asyncio.Future, value: object) -> None:
    if not future.done():
        future.set_result(value)


def _fail(future: asyncio.Future, error: BaseException) -> None:
    if not future.done():
        future.set_exception(error)


class _Stdout:
    """pygls's writer interface over standard output."""

    def __init__(self, stream: BinaryIO) -> None:
        self.stream = stream

    def write(self, data: bytes) -> None:
        self.stream.write(data)
        self.stream.flush()

    def close(self) -> None:
        self.stream.close()


class _Running:
    """The check in the worker thread, and what cancelling it needs."""

    def __init__(self, job: Job) -> None:
        self.job = job
        self.thread_id: int | None = None
        self.cancelled = False


class _Invalid(Exception):
    """A message that did not convert: the JSON-RPC error code and what was wrong."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code, self.message = code, message


def _valid_id(value: object) -> bool:
    return isinstance(value, int | str) and not isinstance(value, bool)


def _why(error: Exception) -> str:
    """What a conversion error says, on one line: each wrong field and its path
    (``Position.line should be in range [0:2147483647], but was -1. @ $.params.position``)."""

    def explain(exc: BaseException, type_: type | None) -> str:
        default = cattrs.v.format_exception(exc, type_)
        return str(exc) if default == "invalid value" and str(exc) else default

    try:
        reasons = cattrs.transform_error(error, format_exception=explain)
    except Exception:  # noqa: BLE001 - not a cattrs error after all
        reasons = [f"{type(error).__name__}: {error}"]
    text = "; ".join(reasons) or type(error).__name__
    return text if len(text) <= MAX_REFUSAL else text[: MAX_REFUSAL - 1] + "…"


class _OneLineRefusals(logging.Filter):
    """pygls logs a request a handler refused (a :class:`JsonRpcException`, such as a bad rename)
    with a full traceback; that is no bug, so it becomes one warning line."""

    def filter(self, record: logging.LogRecord) -> bool:
        error = record.exc_info[1] if record.exc_info else None
        args: tuple[object, ...] = record.args if isinstance(record.args, tuple) else ()
        if isinstance(error, JsonRpcException):
            msg_id = args[0] if args else "?"
            record.msg, record.args = "request %s refused: %s (%s)", (msg_id, error.message, error.code)
            record.exc_info, record.exc_text, record.stack_info = None, None, None
            record.levelno, record.levelname = logging.WARNING, logging.getLevelName(logging.WARNING)
        elif isinstance(record.msg, str) and record.msg.startswith("Unable to deserialize message"):
            last = str(args[-1]).strip().splitlines()[-1:] if args else []
            record.msg, record.args = "unable to convert a message: %s", (last[0] if last else "?",)
        return True


logging.getLogger("pygls.protocol.json_rpc").addFilter(_OneLineRefusals())


class SpdlLanguageServer(LanguageServer):
    def __init__(self) -> None:
        converter = default_converter()
        super().__init__("spdl", __version__, text_document_sync_kind=types.TextDocumentSyncKind.Full,
                         converter_factory=lambda: converter)
        #: the protocol's own converter: messages are converted with it outside ``json.loads``
        self.converter = converter
        self.project = Project()
        self._due = 0.0  # loop time at which the next check may start
        self._wake: asyncio.Event | None = None
        self._idle: asyncio.Event | None = None
        self._checker: asyncio.Task | None = None
        self._running: _Running | None = None
        self._running_lock = threading.Lock()  # between cancelling (loop) and finishing (worker)
        self._preparing: tuple[Analysis, asyncio.Future] | None = None

    # helpers -------------------------------------------------------------------
    def setup_encoding(self) -> None:
        self.project.encoding = encoding_name(self.workspace.position_encoding)

    async def analysis(self, uri: str) -> tuple[str, Analysis | None]:
        """The latest checked analysis of ``uri``'s model, without waiting for a check in flight."""
        path = uri_to_path(uri)
        analysis = self.project.current(path)
        if analysis is None or analysis.ready:
            return path, analysis
        older = self.project.ready.get(analysis.root)
        if older is not None:
            return path, older  # the newest one is still building its caches
        if self._preparing is not None and self._preparing[0] is analysis:
            # its diagnostics are out and there is nothing older: wait for its caches
            await asyncio.wait([self._preparing[1]], timeout=SETTLE_TIMEOUT)
        return path, analysis if analysis.ready else None

    async def settled(self, uri: str) -> tuple[str, Analysis | None]:
        """The analysis of ``uri``'s current text: wait for the checks scheduled or running."""
        if self._idle is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._idle.wait(), SETTLE_TIMEOUT)
        return await self.analysis(uri)

    def where(self, analysis: Analysis, path: str, position: types.Position) -> tuple[int, int]:
        return analysis.lines(path).to_spdl(position)

    async def in_thread(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` in a daemon thread (one that never holds up the server's exit)."""
        loop = asyncio.get_running_loop()
        future: asyncio.Future = loop.create_future()

        def work() -> None:
            try:
                result = fn()
            except BaseException as error:  # noqa: BLE001 - handed to the awaiting request
                loop.call_soon_threadsafe(_fail, future, error)
            else:
                loop.call_soon_threadsafe(_resolve, future, result)

        threading.Thread(target=work, name="spdl-lsp-request", daemon=True).start()
        return await future

    # checking --------------------------------------------------------------------
    def schedule(self, delay: float = 0.0) -> None:
        """Check what is stale ``delay`` seconds from now (a later call moves the time), and
        cancel a check that an edit made useless."""
        loop = asyncio.get_running_loop()
        if self._wake is None or self._idle is None:
            self._wake, self._idle = asyncio.Event(), asyncio.Event()
        self._due = loop.time() + delay
        self._idle.clear()
        self._wake.set()
        if self._checker is None or self._checker.done():
            self._checker = loop.create_task(self._check_loop())
        self.cancel_superseded()

    def cancel_superseded(self) -> None:
        running = self._running
        if running is not None and self.project.superseded(running.job):
            self._cancel(running)
            logger.info("cancelled the check of %s: a newer version supersedes it", running.job.root)

    def _cancel(self, running: _Running) -> None:
        with self._running_lock:
            if running.cancelled:
                return
            running.cancelled = True
            if running.thread_id is not None:
                _raise_in_thread(running.thread_id, CheckCancelled)

    async def _check_loop(self) -> None:
        assert self._wake is not None and self._idle is not None
        loop = asyncio.get_running_loop()
        while True:
            await self._wake.wait()
            self._wake.clear()
            while (wait := self._due - loop.time()) > 0:
                await asyncio.sleep(wait)  # debounce: a change during the sleep moves _due
            try:
                job = self.project.next_job()
                if job is None:
                    self.publish(set())  # what a close took away
                    if not self._wake.is_set():
                        self._idle.set()
                    continue
                await self._check(job)
            except Exception:  # keep checking whatever went wrong with one model
                logger.exception("checking failed")
            self._wake.set()  # more roots may be stale

    async def _check(self, job: Job) -> None:
        """Compile ``job`` in a worker thread, install and publish it, then let the worker prepare it."""
        loop = asyncio.get_running_loop()
        compiled: asyncio.Future[Analysis | None] = loop.create_future()
        prepared: asyncio.Future[bool] = loop.create_future()
        running = _Running(job)

        def work() -> None:
            collecting = gc.isenabled()
            gc.disable()  # until the model is built and frozen (below)
            try:
                try:
                    with self._running_lock:
                        running.thread_id = threading.get_ident()
                        if running.cancelled:
                            raise CheckCancelled
                    analysis = job.run()
                    loop.call_soon_threadsafe(_resolve, compiled, analysis)
                    analysis.prepare()
                    loop.call_soon_threadsafe(_resolve, prepared, True)
                finally:
                    with self._running_lock:
                        running.thread_id = None
                        _raise_in_thread(threading.get_ident(), None)  # disarm one that came late
            except CheckCancelled:
                pass
            except BaseException:  # noqa: BLE001 - logged; the loop goes on
                logger.exception("checking %s failed", job.root)
            finally:
                # An analysis is a million objects without reference cycles (freed by reference
                # counting when replaced); a full pass of the cyclic collector over it stalls every
                # thread, hover included, for a second. Frozen, the collector never walks it.
                gc.freeze()
                if collecting:
                    gc.enable()
                loop.call_soon_threadsafe(_resolve, compiled, None)
                loop.call_soon_threadsafe(_resolve, prepared, False)

        self._running = running
        threading.Thread(target=work, name="spdl-lsp-check", daemon=True).start()
        try:
            analysis = await compiled
            if analysis is None:
                await prepared
                return
            roots = self.project.install(job, analysis)
            if job.root not in roots:  # superseded, or no root any more: no use preparing it
                self._cancel(running)
                self.publish(set())
                await prepared
                return
            self.publish(roots)
            self._preparing = (analysis, prepared)
            if await prepared and self.project.analyses.get(job.root) is analysis:
                self.project.ready[job.root] = analysis
        except asyncio.CancelledError:  # the server is going away: so is the check
            self._cancel(running)
            raise
        finally:
            self._preparing = None
            self._running = None

    def publish(self, compiled: set[str]) -> None:
        """Publish the diagnostics of every file of the models ``compiled``; a file no model
        reports on any more gets an empty list."""
        project = self.project
        current = {project.uri(path): (path, analysis, diagnostics)
                   for path, (analysis, diagnostics) in project.diagnostics().items()}
        sent: dict[str, list[types.Diagnostic]] = {}
        for uri, (path, analysis, diagnostics) in current.items():
            if analysis.root in compiled:
                lines = analysis.lines(path)
                sent[uri] = [features.diagnostic(d, lines, project.uri, analysis) for d in diagnostics]
        for uri in list(project.published):
            if uri not in current:
                sent[uri] = []
                project.published.discard(uri)
        for uri, lsp_diagnostics in sent.items():
            doc = project.documents.get(uri_to_path(uri))
            version = doc.version if doc is not None and doc.uri == uri else None
            self.text_document_publish_diagnostics(
                types.PublishDiagnosticsParams(uri=uri, diagnostics=lsp_diagnostics, version=version)
            )
            if uri in current:
                project.published.add(uri)

    # transport -------------------------------------------------------------------
    def start_io(self, stdin: BinaryIO | None = None, stdout: BinaryIO | None = None) -> None:
        """Serve over stdio with :class:`FrameReader` (pygls's reader stalls for good on a bad frame)."""
        self._stop_event = threading.Event()
        self.protocol.set_writer(_Stdout(stdout or sys.stdout.buffer))
        try:
            asyncio.run(self._serve(stdin or sys.stdin.buffer))
        except BrokenPipeError:
            logger.error("the connection to the client is lost; shutting down")
        except (KeyboardInterrupt, SystemExit):
            pass
        finally:
            self.shutdown()

    async def _serve(self, stdin: BinaryIO) -> None:
        loop = asyncio.get_running_loop()
        chunks: asyncio.Queue[bytes] = asyncio.Queue()

        def pump() -> None:  # a daemon thread: a read blocked on stdin never holds up the exit
            try:  # the file descriptor: a daemon thread blocked inside BufferedReader.read aborts the exit
                fd = stdin.fileno()
                read: Callable[[int], bytes] = lambda n: os.read(fd, n)  # noqa: E731
            except (AttributeError, OSError, ValueError):
                read = getattr(stdin, "read1", stdin.read)
            while True:
                try:
                    chunk = read(READ_SIZE)
                except (OSError, ValueError):
                    chunk = b""
                loop.call_soon_threadsafe(chunks.put_nowait, chunk)
                if not chunk:
                    return

        threading.Thread(target=pump, name="spdl-lsp-stdin", daemon=True).start()
        frames = FrameReader()
        assert self._stop_event is not None
        while not self._stop_event.is_set():
            chunk = await chunks.get()
            if not chunk:
                if frames.pending:
                    logger.error("standard input ended inside a message (%d bytes dropped)", frames.pending)
                break
            for body in frames.feed(chunk):
                self._dispatch(body, frames)

    def _dispatch(self, body: bytes, frames: FrameReader) -> None:
        try:
            data = json.loads(body)
        except ValueError as error:
            logger.error("dropped a message that is not JSON (%s): %.80r", error, body)
            frames.recover(body)
            return
        except RecursionError:
            logger.error("dropped a message nested too deeply to read: %.80r", body)
            return
        try:
            message = self._structure(data)
        except _Invalid as invalid:
            self._refuse(data, invalid)
            return
        try:
            self.protocol.handle_message(message)
        except Exception as error:
            logger.exception("unable to handle a message")
            self.report_server_error(error, JsonRpcException)

    def _structure(self, data: object) -> Any:
        """A parsed message → lsprotocol's type for it, as pygls's ``structure_message`` would make
        it, but raising :class:`_Invalid` with the reason instead of losing the request."""
        if not isinstance(data, dict):
            raise _Invalid(INVALID_REQUEST, f"no JSON-RPC object (a JSON {type(data).__name__})")
        if data.get("jsonrpc") != "2.0":
            raise _Invalid(INVALID_REQUEST, 'no JSON-RPC object (it lacks "jsonrpc": "2.0")')
        if "method" not in data:  # a response to a request of the server's: pygls pairs it with its type
            try:
                return self.protocol.structure_message(data)
            except Exception as error:
                raise _Invalid(INVALID_PARAMS, f"a response that does not convert: {_why(error)}") from None
        method = data["method"]
        if not isinstance(method, str):
            raise _Invalid(INVALID_REQUEST, "the method must be a string")
        request = "id" in data
        if request and not _valid_id(data["id"]):
            raise _Invalid(INVALID_REQUEST, "the id must be a number or a string")
        if request and getattr(self.protocol, "_shutdown", False) and method != types.EXIT:
            raise _Invalid(INVALID_REQUEST, "the server is shutting down")  # pygls would drop it unanswered
        kind = self.protocol.get_message_type(method) or (JsonRPCRequestMessage if request else JsonRPCNotification)
        try:
            return self.converter.structure(data, kind)
        except Exception as error:
            raise _Invalid(INVALID_PARAMS, f"invalid params for {method:.80}: {_why(error)}") from None

    def _refuse(self, data: object, invalid: _Invalid) -> None:
        """Answer a request that did not convert with an error (its id when it has a valid one,
        else null, as JSON-RPC says); a notification or response is only logged. One line each."""
        is_request = isinstance(data, dict) and "method" in data and "id" in data
        if not is_request:
            what = f"notification {data['method']!r}" if isinstance(data, dict) and "method" in data else "message"
            logger.warning("dropped a %.80s: %s", what, invalid.message)
            return
        assert isinstance(data, dict)
        msg_id = data["id"] if _valid_id(data["id"]) else None
        logger.warning("request %r refused: %s (%d)", msg_id, invalid.message, invalid.code)
        # pygls's own writer (it has no public one for a response); a plain dict, so that an unusable
        # id is sent as null, as JSON-RPC says (lsprotocol's types would leave it out)
        error = {"code": invalid.code, "message": invalid.message}
        self.protocol._send_data({"jsonrpc": "2.0", "id": msg_id, "error": error})


server = SpdlLanguageServer()


@server.feature(types.INITIALIZED)
def initialized(ls: SpdlLanguageServer, params: types.InitializedParams) -> None:
    ls.setup_encoding()
    # includes may read anywhere in the workspace the editor opened (and nowhere else)
    folders = [uri_to_path(f.uri) for f in (ls.workspace.folders or {}).values()]
    if not folders and ls.workspace.root_path:
        folders = [ls.workspace.root_path]
    ls.project.include_path = [f for f in folders if f and os.path.isdir(f)]


@server.feature(types.SHUTDOWN)
def on_shutdown(ls: SpdlLanguageServer, params: None) -> None:
    """Free the CPU at once: nobody waits for a check any more."""
    if ls._running is not None:
        ls._cancel(ls._running)


@server.feature(types.TEXT_DOCUMENT_DID_OPEN)
def did_open(ls: SpdlLanguageServer, params: types.DidOpenTextDocumentParams) -> None:
    ls.setup_encoding()
    doc = params.text_document
    ls.project.open(doc.uri, doc.text, doc.version)
    ls.schedule()


@server.feature(types.TEXT_DOCUMENT_DID_CHANGE)
def did_change(ls: SpdlLanguageServer, params: types.DidChangeTextDocumentParams) -> None:
    # full sync: the last change holds the whole text
    text = ls.workspace.get_text_document(params.text_document.uri).source
    ls.project.change(params.text_document.uri, text, params.text_document.version)
    ls.schedule(DEBOUNCE)


@server.feature(types.TEXT_DOCUMENT_DID_SAVE, types.SaveOptions(include_text=True))
def did_save(ls: SpdlLanguageServer, params: types.DidSaveTextDocumentParams) -> None:
    path = uri_to_path(params.text_document.uri)
    doc = ls.project.documents.get(path)
    if params.text is not None and doc is not None:
        ls.project.change(params.text_document.uri, params.text, doc.version)
    else:
        ls.project.saved(params.text_document.uri)
    ls.schedule()


@server.feature(types.TEXT_DOCUMENT_DID_CLOSE)
def did_close(ls: SpdlLanguageServer, params: types.DidCloseTextDocumentParams) -> None:
    ls.project.close(params.text_document.uri)
    ls.schedule()


@server.feature(types.TEXT_DOCUMENT_HOVER)
async def on_hover(ls: SpdlLanguageServer, params: types.HoverParams) -> types.Hover | None:
    path, analysis = await ls.analysis(params.text_document.uri)
    if analysis is None:
        return None
    return hover.hover(analysis, path, *ls.where(analysis, path, params.position))


@server.feature(types.TEXT_DOCUMENT_DEFINITION)
async def on_definition(ls: SpdlLanguageServer, params: types.DefinitionParams) -> list[types.Location] | None:
    path, analysis = await ls.analysis(params.text_document.uri)
    if analysis is None:
        return None
    return features.definition(analysis, path, *ls.where(analysis, path, params.position), ls.project.uri)


@server.feature(types.TEXT_DOCUMENT_REFERENCES)
async def on_references(ls: SpdlLanguageServer, params: types.ReferenceParams) -> list[types.Location] | None:
    path, analysis = await ls.analysis(params.text_document.uri)
    if analysis is None:
        return None
    line, column = ls.where(analysis, path, params.position)
    return features.references(analysis, path, line, column, ls.project.uri, params.context.include_declaration)


@server.feature(types.TEXT_DOCUMENT_DOCUMENT_HIGHLIGHT)
async def on_highlight(ls: SpdlLanguageServer, params: types.DocumentHighlightParams) -> list[types.DocumentHighlight] | None:
    path, analysis = await ls.analysis(params.text_document.uri)
    if analysis is None:
        return None
    return features.document_highlights(analysis, path, *ls.where(analysis, path, params.position))


@server.feature(types.TEXT_DOCUMENT_COMPLETION, types.CompletionOptions(trigger_characters=[".", ">", "["]))
async def on_completion(ls: SpdlLanguageServer, params: types.CompletionParams) -> types.CompletionList:
    path, analysis = await ls.analysis(params.text_document.uri)
    doc = ls.project.documents.get(path)
    if doc is not None:
        text, lines = doc.text, doc.lines(ls.project.encoding)
    else:
        text = analysis.text(path) if analysis is not None else ""
        lines = LineTable(text, ls.project.encoding)
    line, column = lines.to_spdl(params.position)
    items = completion.complete(analysis, path, text, lines.offset(line, column), line, column)
    return types.CompletionList(is_incomplete=False, items=items)


@server.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
async def on_symbols(ls: SpdlLanguageServer, params: types.DocumentSymbolParams) -> list[types.DocumentSymbol]:
    path, analysis = await ls.settled(params.text_document.uri)  # the editor keeps the outline
    if analysis is None:
        return []
    return features.document_symbols(analysis, path)


@server.feature(types.TEXT_DOCUMENT_FORMATTING)
async def on_formatting(ls: SpdlLanguageServer, params: types.DocumentFormattingParams) -> list[types.TextEdit] | None:
    path = uri_to_path(params.text_document.uri)
    doc = ls.project.documents.get(path)
    if doc is None or oversized(doc.text) is not None:  # not parsed: its diagnostic says why
        return None
    text, lines = doc.text, doc.lines(ls.project.encoding)
    return await ls.in_thread(lambda: features.formatting(text, path, lines))


@server.feature(types.TEXT_DOCUMENT_PREPARE_RENAME)
async def on_prepare_rename(ls: SpdlLanguageServer, params: types.PrepareRenameParams):
    path, analysis = await ls.settled(params.text_document.uri)
    if analysis is None:
        return None
    return features.prepare_rename(analysis, path, *ls.where(analysis, path, params.position))


@server.feature(types.TEXT_DOCUMENT_RENAME)
async def on_rename(ls: SpdlLanguageServer, params: types.RenameParams) -> types.WorkspaceEdit | None:
    try:
        features.check_new_name(params.new_name)  # a name the language refuses: at once, whatever the check
    except features.RenameRefused as refused:
        raise JsonRpcException(str(refused), code=REQUEST_FAILED) from None
    path, analysis = await ls.settled(params.text_document.uri)  # edits must fit the current text
    if analysis is None:
        return None
    line, column = ls.where(analysis, path, params.position)
    try:
        return features.rename(analysis, path, line, column, params.new_name, ls.project.uri)
    except features.RenameRefused as refused:
        raise JsonRpcException(str(refused), code=REQUEST_FAILED) from None


def main() -> int:
    """Serve over stdio until the client says ``exit``: 0 after a ``shutdown`` request, else 1 (as LSP says)."""
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr, format="spdl lsp: %(levelname)s: %(message)s")
    server.start_io()
    # pygls closed standard output with the connection; later flushes must not fail on it
    sys.stdout = open(os.devnull, "w", encoding="utf-8")  # noqa: SIM115
    return 0 if getattr(server.protocol, "_shutdown", False) else 1
