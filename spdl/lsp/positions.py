"""Positions: spdl's spans ↔ LSP positions.

spdl counts lines and columns from 1, in code points, and a span's
``end_column`` is exclusive. LSP counts both from 0 and measures a column in
*code units* of the negotiated encoding: UTF-16 unless the client offered
another one (``general.positionEncodings``), so an ``é`` is one unit and an
emoji two. A line ends at ``\\n``, ``\\r\\n`` or a bare ``\\r``, as the LSP
specification says and as spdl's lexer counts lines; the line end is part of no
line's text, so a column never lands between a ``\\r`` and its ``\\n``.
"""

from __future__ import annotations

import bisect
import re

from lsprotocol import types

from spdl.diagnostics import Span

UTF8, UTF16, UTF32 = "utf-8", "utf-16", "utf-32"

#: a line end: CR LF, a bare CR or LF (CR LF first: it is one line end, not two)
_NEWLINE = re.compile(r"\r\n|\r|\n")
_LF = re.compile(r"\n")


def units(text: str, encoding: str = UTF16) -> int:
    """Length of ``text`` in code units of ``encoding``."""
    if encoding == UTF32:
        return len(text)
    if encoding == UTF8:
        return len(text.encode("utf-8", "surrogatepass"))
    if text.isascii():
        return len(text)
    return len(text) + sum(1 for ch in text if ord(ch) > 0xFFFF)


def column_to_units(line: str, column: int, encoding: str = UTF16) -> int:
    """1-based code-point ``column`` of ``line`` → 0-based code units (past the end: one unit a column)."""
    index = max(0, column - 1)
    if index <= len(line):
        return units(line[:index], encoding)
    return units(line, encoding) + index - len(line)


def units_to_column(line: str, character: int, encoding: str = UTF16) -> int:
    """0-based code units → 1-based code-point column; a position inside a character snaps to its start."""
    if character <= 0:
        return 1
    if encoding == UTF32 or line.isascii():
        return min(character, len(line)) + 1
    count = 0
    for i, ch in enumerate(line):
        width = units(ch, encoding)
        if count + width > character:
            return i + 1
        count += width
    return len(line) + 1


class LineTable:
    """Line starts of one text, for converting between offsets, spdl columns and LSP positions."""

    def __init__(self, text: str, encoding: str = UTF16):
        self.text = text
        self.encoding = encoding
        newline = _NEWLINE if "\r" in text else _LF  # the plain pattern: 2.5 times as fast
        self.starts = [0] + [m.end() for m in newline.finditer(text)]

    @property
    def line_count(self) -> int:
        return len(self.starts)

    def line(self, index: int) -> str:
        """The text of 0-based line ``index`` without its newline ('' past the end)."""
        if index < 0 or index >= len(self.starts):
            return ""
        start = self.starts[index]
        if index + 1 == len(self.starts):
            return self.text[start:]
        end = self.starts[index + 1] - 1  # the line end's last character, `\n` or a bare `\r`
        if end > start and self.text[end] == "\n" and self.text[end - 1] == "\r":
            end -= 1
        return self.text[start:end]

    # spdl (1-based, code points) ----------------------------------------------
    def offset(self, line: int, column: int) -> int:
        """Offset of a 1-based line and code-point column (clamped to the text)."""
        if line < 1:
            return 0
        if line > len(self.starts):
            return len(self.text)
        start = self.starts[line - 1]
        return min(start + max(0, column - 1), start + len(self.line(line - 1)))

    def line_col(self, offset: int) -> tuple[int, int]:
        """Offset → 1-based line and code-point column."""
        offset = max(0, min(offset, len(self.text)))
        index = bisect.bisect_right(self.starts, offset) - 1
        return index + 1, offset - self.starts[index] + 1

    def slice(self, span: Span) -> str:
        return self.text[self.offset(span.line, span.column) : self.offset(span.end_line, span.end_column)]

    # LSP (0-based, code units) ---------------------------------------------------
    def position(self, line: int, column: int) -> types.Position:
        """1-based line and code-point column → LSP position."""
        index = max(0, line - 1)
        return types.Position(line=index, character=column_to_units(self.line(index), column, self.encoding))

    def range(self, span: Span) -> types.Range:
        return types.Range(start=self.position(span.line, span.column), end=self.position(span.end_line, span.end_column))

    def to_spdl(self, position: types.Position) -> tuple[int, int]:
        """LSP position → 1-based line and code-point column."""
        return position.line + 1, units_to_column(self.line(position.line), position.character, self.encoding)

    def position_offset(self, position: types.Position) -> int:
        line, column = self.to_spdl(position)
        return self.offset(line, column)

    def offset_position(self, offset: int) -> types.Position:
        return self.position(*self.line_col(offset))

    def end(self) -> types.Position:
        """The position just after the last character."""
        last = len(self.starts) - 1
        return types.Position(line=last, character=units(self.line(last), self.encoding))

    def whole(self) -> types.Range:
        return types.Range(start=types.Position(line=0, character=0), end=self.end())


def encoding_name(kind) -> str:
    """A ``PositionEncodingKind`` (or its string) → one of UTF8, UTF16, UTF32."""
    value = getattr(kind, "value", kind) or UTF16
    return value if value in (UTF8, UTF16, UTF32) else UTF16
