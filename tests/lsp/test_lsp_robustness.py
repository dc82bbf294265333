"""What a careless or hostile client sends: invalid parameters, documents that are no files,
absurd rename targets and huge documents. Every request gets an answer, every refusal one log line.

Raw JSON-RPC (:mod:`raw_lsp`), so that the messages can be as broken as a client may make them."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytest.importorskip("pygls")

from raw_lsp import RawServer, frame, request  # noqa: E402

from spdl.lang.parser import MAX_NAME  # noqa: E402
from spdl.lang.sources import max_source_bytes  # noqa: E402

INVALID_REQUEST, INVALID_PARAMS, REQUEST_FAILED = -32600, -32602, -32803
MODEL = "operation grasp;\nrobot arm { can grasp = 1 s; }\njob pick { plan { grasp } }\n"
POSITIONED = ["textDocument/hover", "textDocument/definition", "textDocument/references",
              "textDocument/documentHighlight", "textDocument/completion", "textDocument/prepareRename"]


@pytest.fixture
def server():
    s = RawServer()
    try:
        s.initialize()
        yield s
    finally:
        if s.process.returncode is None:
            s.process.kill()
            s.process.wait()


def at(uri: str, line: int, character: int, **extra) -> dict:
    return {"textDocument": {"uri": uri}, "position": {"line": line, "character": character}, **extra}


def params_for(method: str, uri: str, line: int, character: int) -> dict:
    if method == "textDocument/references":
        return at(uri, line, character, context={"includeDeclaration": True})
    return at(uri, line, character)


def refusals(stderr: bytes) -> list[str]:
    return [line for line in stderr.decode().splitlines() if "refused" in line]


def test_a_request_with_invalid_params_gets_an_error_with_its_id(server):
    uri = "file:///m.spd"
    server.open(uri, MODEL)
    server.diagnostics(uri)
    sent = 0
    for method in POSITIONED:
        for line in (-1, 2**31):
            sent += 1
            server.send(frame(request(sent, method, params_for(method, uri, line, 0))))
            answer = server.response(sent)
            assert "result" not in answer, (method, line, answer)
            assert answer["error"]["code"] == INVALID_PARAMS
            assert "Position.line" in answer["error"]["message"], answer
    # a missing field, a field of the wrong type, no params at all
    for i, params in enumerate([{"textDocument": {"uri": uri}}, at(uri, "one", 0), None], start=100):
        server.send(frame(request(i, "textDocument/hover", params)))
        assert server.response(i)["error"]["code"] == INVALID_PARAMS
    # not a JSON-RPC request: the id is still answered; an id of the wrong type is answered as null
    server.send(frame({"id": 200, "method": "textDocument/hover", "params": at(uri, 0, 0)}))
    assert server.response(200)["error"]["code"] == INVALID_REQUEST
    server.send(frame({"jsonrpc": "2.0", "id": [1], "method": "textDocument/hover", "params": at(uri, 0, 0)}))
    assert server.response(None)["error"]["code"] == INVALID_REQUEST
    # the server is still there, and answers a good request at the largest valid line
    server.send(frame(request(300, "textDocument/hover", at(uri, 2**31 - 1, 2**31 - 1))))
    assert server.response(300) == {"jsonrpc": "2.0", "id": 300, "result": None}
    server.send(frame(request(301, "textDocument/hover", at(uri, 1, 7))))
    assert "robot arm" in server.response(301)["result"]["contents"]["value"]
    assert server.shutdown() == 0
    log = server.stderr.decode()
    assert "Traceback" not in log, log
    assert len(refusals(server.stderr)) == sent + 5, log  # one line each


def test_a_request_after_shutdown_is_answered():
    server = RawServer()
    try:
        server.initialize()
        server.send(frame(request(1, "shutdown")))
        assert server.response(1)["result"] is None
        server.send(frame(request(2, "textDocument/hover", at("file:///m.spd", 0, 0))))
        assert server.response(2)["error"]["code"] == INVALID_REQUEST
        server.send(frame({"jsonrpc": "2.0", "method": "exit"}))
        assert server.close() == 0
    finally:
        if server.process.returncode is None:
            server.process.kill()


@pytest.mark.parametrize("uri", ["vscode-vfs://github/o/r/m.spd", "untitled:Untitled-1"])
def test_a_document_that_is_no_file_gets_its_own_diagnostics_and_reads_no_include(server, uri, tmp_path):
    text = 'include "lib.spd";\n' + MODEL + "job place { plan { grab } }\n"
    server.open(uri, text)
    published = server.diagnostics(uri)
    assert published["version"] == 1
    (include,) = published["diagnostics"]  # the unknown `grab` is held back: the include may declare it
    assert include["code"] == "E501"
    assert include["range"]["start"] == {"line": 0, "character": 8}  # at the include's path
    assert "no file on disk" in include["message"] and uri in include["message"]
    # definition of the include: nothing was read, nothing to open
    server.send(frame(request(1, "textDocument/definition", at(uri, 0, 10))))
    assert server.response(1)["result"] is None
    # hover and rename work in it, with edits for its own URI
    server.send(frame(request(2, "textDocument/rename", at(uri, 2, 7, newName="gripper"))))
    changes = server.response(2)["result"]["changes"]
    assert list(changes) == [uri]
    assert server.shutdown() == 0
    published_to = {m["params"]["uri"] for m in server.seen if m.get("method") == "textDocument/publishDiagnostics"}
    assert published_to == {uri}  # no mangled file: URI beside it


def test_an_include_beside_the_servers_directory_is_not_read_for_a_document_that_is_no_file(tmp_path):
    """The server runs in ``tmp_path``, which holds a ``lib.spd``: an untitled buffer's include must not read it."""
    (tmp_path / "lib.spd").write_text("operation secret_operation;\n", encoding="utf-8")
    server = RawServer(cwd=tmp_path)
    try:
        server.initialize()
        server.open("untitled:Untitled-1", 'include "lib.spd";\njob j { plan { secret_operation } }\n')
        diagnostics = server.diagnostics("untitled:Untitled-1")["diagnostics"]
        assert [d["code"] for d in diagnostics] == ["E501"]
        assert server.shutdown() == 0
    finally:
        if server.process.returncode is None:
            server.process.kill()


@pytest.mark.parametrize("name, why", [
    ("x" * 10_000, f"at most {MAX_NAME}"),
    ("x" * (MAX_NAME + 1), f"at most {MAX_NAME}"),
    ("robot", "reserved word"),
    ("2arm", "not a valid name"),
    ("arm-2", "not a valid name"),
    ("arm\n", "not a valid name"),
    ("", "not a valid name"),
])
def test_rename_refuses_names_the_language_refuses(server, name, why):
    uri = "file:///m.spd"
    server.open(uri, MODEL)
    server.diagnostics(uri)
    server.send(frame(request(1, "textDocument/rename", at(uri, 1, 7, newName=name))))
    answer = server.response(1)
    assert answer["error"]["code"] == REQUEST_FAILED and why in answer["error"]["message"], answer
    assert len(answer["error"]["message"]) < 200  # a 10,000-character name is not quoted back
    # the longest name allowed is taken
    server.send(frame(request(2, "textDocument/rename", at(uri, 1, 7, newName="a" * MAX_NAME))))
    assert server.response(2)["result"]["changes"][uri]
    assert server.shutdown() == 0
    assert "Traceback" not in server.stderr.decode()
    assert len(refusals(server.stderr)) == 1


def _peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return 0.0


def test_an_oversized_document_gets_one_diagnostic_at_once_and_every_request_stays_cheap(server):
    uri = "file:///big.spd"
    job = "job j{} {{ plan {{ grasp }} }}\n"
    cap = max_source_bytes()  # the server's limit ($SPDL_MAX_SOURCE_BYTES or 16 MiB)
    count = cap // len(job.format(0)) + 1000
    text = MODEL + "".join(job.format(i) for i in range(count))
    assert len(text.encode()) > cap
    start = time.perf_counter()
    server.open(uri, text)
    published = server.diagnostics(uri, timeout=30)
    took = time.perf_counter() - start
    (diagnostic,) = published["diagnostics"]
    assert diagnostic["code"] == "E005" and f"{cap:,} bytes" in diagnostic["message"]
    assert diagnostic["range"]["start"] == {"line": 0, "character": 0}
    assert took < 5, f"{took:.1f} s to the diagnostic"
    last = text.count("\n")
    asks = [
        ("textDocument/completion", at(uri, last - 1, 17)),
        ("textDocument/hover", at(uri, last - 1, 5)),
        ("textDocument/documentSymbol", {"textDocument": {"uri": uri}}),
        ("textDocument/formatting", {"textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": True}}),
        ("textDocument/rename", at(uri, last - 1, 5, newName="k")),
    ]
    for i, (method, params) in enumerate(asks, start=1):
        asked = time.perf_counter()
        server.send(frame(request(i, method, params)))
        answer = server.response(i, timeout=30)
        assert time.perf_counter() - asked < 2, method
        assert "result" in answer or answer["error"]["code"] == REQUEST_FAILED, (method, answer)
    assert _peak_rss_mib(server.process.pid) < 1024
    assert server.shutdown() == 0


def test_a_big_document_under_the_cap_keeps_the_outline_bounded(server):
    from spdl.lsp.features import MAX_SYMBOLS

    uri = "file:///many.spd"
    text = MODEL + "".join(f"job j{i} {{ plan {{ grasp }} }}\n" for i in range(MAX_SYMBOLS // 2))  # 3 symbols a job
    server.open(uri, text)
    server.diagnostics(uri, timeout=60)
    server.send(frame(request(1, "textDocument/documentSymbol", {"textDocument": {"uri": uri}})))
    symbols = server.response(1)["result"]

    def count(symbols: list[dict]) -> int:
        return sum(1 + count(s.get("children") or []) for s in symbols)

    assert MAX_SYMBOLS <= count(symbols) <= MAX_SYMBOLS + 5
    assert symbols[-1]["name"] != f"j{MAX_SYMBOLS // 2 - 1}"  # the end was cut
    assert server.shutdown() == 0


def test_completion_in_a_big_document_scans_a_window_from_a_statement_start():
    from spdl.lsp.completion import SCAN_WINDOW, context_at, scan_start

    head = "operation grasp, weld;\nrobot arm { can grasp = 1 s; }\n"
    body = "".join(f"job j{i} {{\n    plan {{ grasp }}\n}}\n" for i in range(SCAN_WINDOW // 10))
    text = head + body + "job last {\n    plan { gr"
    start = scan_start(text, len(text))
    assert 0 < len(text) - start <= SCAN_WINDOW
    assert text[start:].startswith("job ") and text[start - 1] == "\n"  # a top-level statement, not a body line
    assert context_at(text[start:])[0] == context_at(text)[0]  # the same context as from the whole text
    assert scan_start(text, 100) == 0  # a short prefix is scanned whole
    # no statement keyword in the window: from its first whole line (after CR LF or a bare CR)
    for end in ("\r\n", "\r", "\n"):
        flat = "y " * SCAN_WINDOW + end + "z " * (SCAN_WINDOW // 4)
        start = scan_start(flat, len(flat))
        assert flat[:start].endswith(end) and flat[start:].startswith("z "), repr(end)
