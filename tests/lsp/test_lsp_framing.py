"""Broken frames: the reader logs and drops them and the server answers the next request."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("pygls")

from raw_lsp import RawServer, frame, hover_request, request  # noqa: E402

from spdl.lsp.framing import FrameReader  # noqa: E402

GOOD = {"jsonrpc": "2.0", "method": "x", "params": {"text": "é"}}


def bodies(*chunks: bytes, reader: FrameReader | None = None) -> list[bytes]:
    reader = reader or FrameReader()
    return [body for chunk in chunks for body in reader.feed(chunk)]


def test_well_formed_frames_in_any_chunks():
    stream = frame(GOOD) * 3
    assert bodies(stream) == [json.dumps(GOOD).encode()] * 3
    # byte by byte: a header split anywhere is still found
    assert bodies(*[stream[i:i + 1] for i in range(len(stream))]) == [json.dumps(GOOD).encode()] * 3
    # other headers, lower case, bare line feeds, stray line ends between frames
    body = json.dumps(GOOD).encode()
    odd = (b"content-length: %d\r\nContent-Type: application/vscode-jsonrpc; charset=utf-8\r\n\r\n" % len(body) + body
           + b"\r\n" + b"Content-Length:%d\n\n" % len(body) + body)
    assert bodies(odd) == [body, body]


def test_a_short_length_costs_that_message_only(caplog):
    body = json.dumps(GOOD).encode()
    got = bodies(frame(GOOD, len(body) - 5) + frame(GOOD))
    assert got == [body[:-5], body]
    assert "skipped" in caplog.text


def test_a_long_length_is_recovered_from_inside_the_body():
    reader = FrameReader()
    body = json.dumps(GOOD).encode()
    got = []
    for each in reader.feed(frame(GOOD, len(body) + 30) + frame(GOOD) + frame(GOOD)):
        got.append(each)
        if each != body:  # what the server does with a body that is not JSON, before reading on
            assert each.startswith(body) and b"Content-Length" in each
            reader.recover(each)
    assert got[1:] == [body, body]


@pytest.mark.parametrize("bad", [
    b"Garbage\r\n\r\n",
    b"Content-Length: abc\r\n\r\n{}",
    b"Content-Length: 5\r\nContent-Length: 6\r\n\r\n{}",
    b"Content-Type: text\r\n\r\n{}",
    b"{\"jsonrpc\": \"2.0\"}",
    b"x" * 70_000,  # a header block too long to be one
])
def test_malformed_headers_are_skipped(bad, caplog):
    assert bodies(bad + frame(GOOD)) == [json.dumps(GOOD).encode()]
    assert "dropped" in caplog.text


def test_a_huge_length_is_dropped_in_bounded_memory(caplog):
    reader = FrameReader(max_body=1000)
    got = bodies(b"Content-Length: 10000000000000\r\n\r\n", b"y" * 50_000, b"y" * 50_000, frame(GOOD), reader=reader)
    assert got == [json.dumps(GOOD).encode()]
    assert "limit is 1000" in caplog.text
    assert reader.pending == 0


# ----------------------------------------------------------------- the server itself
def test_the_server_answers_after_every_kind_of_broken_frame():
    server = RawServer()
    try:
        server.initialize()
        good = json.dumps(hover_request(1)).encode()
        broken = [
            frame(hover_request(100), len(good) - 10),  # Content-Length shorter than the body
            frame(hover_request(101), len(good) + 40),  # longer: it runs into the next frame
            b"Garbage: \xff\r\nnot a header\r\n\r\n",  # malformed header
            b"Content-Length: twelve\r\n\r\n{}",
            b"Content-Length: 99999999999\r\n\r\n" + b"z" * 100_000,  # over the 64 MiB cap
            frame(b"this is not json"),
            frame(b"[1, 2, 3]"),
            frame(b'{"no": "jsonrpc"}'),
            frame(b"\xff\xfe"),  # not UTF-8
        ]
        for i, bad in enumerate(broken, start=1):
            server.send(bad + frame(hover_request(i)))
            assert server.response(i) == {"jsonrpc": "2.0", "id": i, "result": None}, f"after broken frame {i}"
        # a request cut in two writes still arrives whole
        whole = frame(request(50, "textDocument/documentSymbol", {"textDocument": {"uri": "file:///nowhere.spd"}}))
        server.send(whole[:7])
        server.send(whole[7:])
        assert server.response(50)["result"] == []
        assert server.shutdown() == 0
    finally:
        if server.process.returncode is None:
            server.process.kill()
    log = server.stderr.decode()
    for said in ("skipped", "malformed header", "bad Content-Length", "limit is 67108864", "not JSON",
                 "no JSON-RPC object"):
        assert said in log, (said, log)


def test_input_ending_inside_a_message_exits_with_a_message():
    server = RawServer()
    server.initialize()
    server.send(b"Content-Length: 100\r\n\r\n{\"jsonrpc\"")
    code = server.close()
    assert code == 1  # no shutdown request came (LSP's exit code then)
    assert b"ended inside a message" in server.stderr
