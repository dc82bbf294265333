"""LSP base-protocol framing that survives a broken client.

pygls's own reader trusts every ``Content-Length``: one frame whose length is
shorter than its body leaves the rest of the body in front of the next header,
the header no longer matches, and the server stays alive but silent forever.
:class:`FrameReader` is a sans-IO parser (bytes in, bodies out) that instead
logs what it drops and *resynchronises* on the next ``Content-Length:`` header:

* a malformed header block (no colon, no or a non-numeric ``Content-Length``,
  a block longer than :data:`MAX_HEADER`): skip to the next header;
* a ``Content-Length`` over :data:`MAX_BODY` (64 MiB): drop the frame, skipping
  its body up to the next header, in bounded memory;
* a body that is not JSON (the length was wrong): :meth:`FrameReader.recover`
  re-reads from a header found inside it, so a too-long length costs one
  message, not the stream.

Header blocks may end lines with ``\\n`` as well as ``\\r\\n``; names are
case-insensitive, other headers (``Content-Type``) are ignored.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator

logger = logging.getLogger(__name__)

#: the largest body accepted; a larger frame is dropped (an editor's message is far smaller)
MAX_BODY = 64 * 1024 * 1024
#: the longest header block; a longer one is garbage
MAX_HEADER = 64 * 1024

_HEADER = re.compile(rb"content-length[ \t]*:", re.IGNORECASE)
_BLANK_LINE = re.compile(rb"\r?\n\r?\n")
_LINE_END = re.compile(rb"\r?\n")
_TOKEN = re.compile(rb"[!#$%&'*+.^_`|~0-9A-Za-z-]+")
#: bytes kept while scanning, so that a header split across two reads is still found
_KEEP = len(b"content-length :") + 8


class FrameReader:
    """Split a byte stream into message bodies; never stall on bad input."""

    def __init__(self, max_body: int = MAX_BODY, max_header: int = MAX_HEADER) -> None:
        self.max_body = max_body
        self.max_header = max_header
        self._buf = bytearray()
        self._length: int | None = None  # the body length once a header block is read
        self._scanning = False  # skipping bytes up to the next header
        self._skipped = 0

    @property
    def pending(self) -> int:
        """Bytes received but not yet part of a whole message (at end of input: what was lost)."""
        return len(self._buf)

    def feed(self, data: bytes) -> Iterator[bytes]:
        """Add ``data``; yield every body it completes."""
        self._buf += data
        while True:
            if self._scanning and not self._scan():
                return
            if self._length is None and not self._headers():
                return
            if self._length is None:
                continue  # the block was dropped: look again
            if len(self._buf) < self._length:
                return
            body = bytes(self._buf[: self._length])
            del self._buf[: self._length]
            self._length = None
            yield body

    def recover(self, body: bytes) -> None:
        """``body`` was not a message: if it holds a header (its length overran into the next
        frame), read again from there."""
        found = _HEADER.search(body, 1)
        if found is not None:
            logger.warning("resynchronising on a header found inside the dropped body")
            self._buf[:0] = body[found.start():]
            self._length = None
            self._scanning = False

    # ------------------------------------------------------------------------------
    def _scan(self) -> bool:
        """Drop bytes up to the next header; True when one starts the buffer."""
        found = _HEADER.search(self._buf)
        if found is None:
            drop = max(0, len(self._buf) - _KEEP)
            self._skipped += drop
            del self._buf[:drop]
            return False
        self._skipped += found.start()
        del self._buf[: found.start()]
        logger.warning("skipped %d bytes to the next Content-Length header", self._skipped)
        self._scanning = False
        self._skipped = 0
        return True

    def _resync(self, why: str, *args: object, skip: int = 1) -> None:
        """Log ``why``, drop ``skip`` bytes (a well-formed but unusable block: all of it; garbage: one
        byte, since a header may be glued to its end), then skip to the next header."""
        logger.error(why, *args)
        del self._buf[:skip]
        self._skipped = skip
        self._scanning = True

    def _headers(self) -> bool:
        """Read the header block at the front of the buffer; False when more bytes are needed."""
        stripped = len(self._buf) - len(self._buf.lstrip(b"\r\n"))
        if stripped:
            del self._buf[:stripped]  # stray line ends between frames
        end = _BLANK_LINE.search(self._buf, 0, self.max_header + 4)
        if end is None:
            if len(self._buf) > self.max_header:
                self._resync("dropped a header block of more than %d bytes", self.max_header)
                return True
            if self._buf and not _could_start_header(bytes(self._buf[:_KEEP])):
                self._resync("dropped bytes that are not a header: %.60r", bytes(self._buf[:60]))
                return True
            return False
        block = bytes(self._buf[: end.start()])
        length: int | None = None
        for line in _LINE_END.split(block):
            name, colon, value = line.partition(b":")
            if not colon or not _TOKEN.fullmatch(name.strip()):
                self._resync("dropped a malformed header line: %.80r", line)
                return True
            if name.strip().lower() == b"content-length":
                value = value.strip()
                if not value.isdigit() or (length is not None and int(value) != length):
                    self._resync("dropped a frame with a bad Content-Length: %.40r", value, skip=end.end())
                    return True
                length = int(value)
        if length is None:
            self._resync("dropped a header block without Content-Length: %.80r", block, skip=end.end())
            return True
        del self._buf[: end.end()]
        if length > self.max_body:
            logger.error("dropped a frame of %d bytes (the limit is %d); skipping its body", length, self.max_body)
            self._scanning = True
            return True
        self._length = length
        return True


def _could_start_header(head: bytes) -> bool:
    """Whether ``head`` (the start of a partial header block) may still become a header line."""
    line = _LINE_END.split(head, 1)[0]
    name = line.partition(b":")[0]
    return not name or _TOKEN.fullmatch(name.rstrip(b" \t")) is not None
