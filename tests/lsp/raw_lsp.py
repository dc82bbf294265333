"""Test helper: ``python -m spdl lsp`` driven with raw bytes, to feed it broken frames.

Every wait has a timeout: a server that goes silent fails the test, never hangs it."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: seconds any one answer may take (generous: a loaded 2-core machine)
TIMEOUT = 20


def frame(message: dict | bytes, length: int | None = None) -> bytes:
    """A base-protocol frame; ``length`` overrides the true Content-Length."""
    body = message if isinstance(message, bytes) else json.dumps(message).encode()
    return b"Content-Length: %d\r\n\r\n" % (len(body) if length is None else length) + body


def request(id: int, method: str, params: object = None) -> dict:
    return {"jsonrpc": "2.0", "id": id, "method": method, "params": params}


def hover_request(id: int) -> dict:
    """A hover on a document nobody opened: the server answers ``null`` at once."""
    return request(id, "textDocument/hover",
                   {"textDocument": {"uri": "file:///nowhere.spd"}, "position": {"line": 0, "character": 0}})


class RawServer:
    def __init__(self, cwd: Path | None = None) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        self.process = subprocess.Popen([sys.executable, "-m", "spdl", "lsp"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd or ROOT, env=env)
        self.messages: queue.Queue[dict] = queue.Queue()
        #: every message :meth:`wait_for` has read, in order
        self.seen: list[dict] = []
        self.stderr = b""
        threading.Thread(target=self._read_stdout, daemon=True).start()
        self._stderr = threading.Thread(target=self._read_stderr, daemon=True)
        self._stderr.start()

    def _read_stdout(self) -> None:
        out = self.process.stdout
        assert out is not None
        while True:
            length = None
            while True:
                line = out.readline()
                if not line:
                    return
                if line.lower().startswith(b"content-length:"):
                    length = int(line.split(b":")[1])
                if line in (b"\r\n", b"\n") and length is not None:
                    break
            self.messages.put(json.loads(out.read(length)))

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None
        self.stderr = self.process.stderr.read()

    def send(self, data: bytes) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(data)
        self.process.stdin.flush()

    def response(self, id: int | None, timeout: float = TIMEOUT) -> dict:
        """The response to request ``id`` (notifications and other responses are skipped, and kept in :attr:`seen`)."""
        return self.wait_for(lambda m: m.get("id", "absent") == id and "method" not in m, f"a response to request {id}", timeout)

    def wait_for(self, wanted, what: str, timeout: float = TIMEOUT) -> dict:
        """The first message for which ``wanted(message)`` holds; every message read is kept in :attr:`seen`."""
        for message in self.seen:
            if wanted(message):
                return message
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {what} within {timeout} s")
            try:
                message = self.messages.get(timeout=left)
            except queue.Empty:
                continue
            self.seen.append(message)
            if wanted(message):
                return message

    def diagnostics(self, uri: str, timeout: float = TIMEOUT) -> dict:
        """The first ``publishDiagnostics`` for ``uri`` (its params)."""
        return self.wait_for(lambda m: m.get("method") == "textDocument/publishDiagnostics" and m["params"]["uri"] == uri,
                             f"diagnostics for {uri}", timeout)["params"]

    def open(self, uri: str, text: str, version: int = 1) -> None:
        doc = {"uri": uri, "languageId": "spd", "version": version, "text": text}
        self.send(frame({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": doc}}))

    def initialize(self) -> None:
        self.send(frame(request(0, "initialize", {"processId": None, "rootUri": None, "capabilities": {}})))
        assert "result" in self.response(0)
        self.send(frame({"jsonrpc": "2.0", "method": "initialized", "params": {}}))

    def close(self, timeout: float = TIMEOUT) -> int:
        """Close standard input and wait for the exit; the exit code."""
        assert self.process.stdin is not None
        self.process.stdin.close()
        try:
            code = self.process.wait(timeout)
        finally:
            if self.process.returncode is None:
                self.process.kill()
                self.process.wait()
        self._stderr.join(timeout)
        return code

    def shutdown(self, id: int = 999) -> int:
        self.send(frame(request(id, "shutdown")))
        assert self.response(id).get("result", "missing") is None
        self.send(frame({"jsonrpc": "2.0", "method": "exit"}))
        return self.close()
