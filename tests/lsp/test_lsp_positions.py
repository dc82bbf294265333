"""spdl's 1-based code-point columns ↔ LSP's 0-based code units."""

from __future__ import annotations

import pytest

pytest.importorskip("lsprotocol")

from lsprotocol import types  # noqa: E402

from spdl.diagnostics import Span  # noqa: E402
from spdl.lsp.positions import (  # noqa: E402
    UTF8,
    UTF16,
    UTF32,
    LineTable,
    column_to_units,
    encoding_name,
    units,
    units_to_column,
)


def test_units_per_encoding():
    assert units("abc") == 3
    assert units("é") == 1 and units("é", UTF8) == 2 and units("é", UTF32) == 1
    assert units("😀") == 2 and units("😀", UTF8) == 4 and units("😀", UTF32) == 1
    assert units("a€😀b") == 5


@pytest.mark.parametrize(
    "line, column, expected",
    [
        ("grab", 1, 0),
        ("grab", 5, 4),  # the exclusive end of the line
        ("é grab", 3, 2),
        ("😀 grab", 3, 3),  # the emoji is two UTF-16 units
        ("/* é😀 */ grab", 11, 11),
        ("ab", 6, 5),  # past the end: one unit a column
    ],
)
def test_column_to_utf16(line, column, expected):
    assert column_to_units(line, column) == expected
    if column <= len(line) + 1:
        assert units_to_column(line, expected) == column


def test_units_to_column_snaps_inside_a_surrogate_pair():
    assert units_to_column("😀x", 1) == 1  # between the two halves: the emoji's start
    assert units_to_column("😀x", 2) == 2
    assert units_to_column("😀x", 99) == 3
    assert units_to_column("abc", -1) == 1


def test_other_encodings():
    assert column_to_units("é😀x", 3, UTF8) == 6
    assert units_to_column("é😀x", 6, UTF8) == 3
    assert column_to_units("é😀x", 3, UTF32) == 2
    assert units_to_column("é😀x", 2, UTF32) == 3


def test_line_table_ranges_and_offsets():
    text = "point a;\n// é😀\njob 😀 { }\r\nlast"
    table = LineTable(text)
    assert table.line_count == 4
    assert table.line(1) == "// é😀" and table.line(3) == "last" and table.line(9) == ""
    span = Span("f", 3, 7, 3, 8)  # `{` after the emoji
    assert table.range(span) == types.Range(start=types.Position(line=2, character=7), end=types.Position(line=2, character=8))
    assert table.slice(span) == "{"
    assert table.to_spdl(types.Position(line=2, character=7)) == (3, 7)
    offset = text.index("{")
    assert table.line_col(offset) == (3, 7)
    assert table.position_offset(types.Position(line=2, character=7)) == offset
    assert table.offset_position(offset) == types.Position(line=2, character=7)
    assert table.end() == types.Position(line=3, character=4)
    assert table.whole().start == types.Position(line=0, character=0)


def test_utf8_line_table():
    table = LineTable("é x", UTF8)
    assert table.position(1, 3) == types.Position(line=0, character=3)


def test_encoding_names():
    assert encoding_name(types.PositionEncodingKind.Utf8) == UTF8
    assert encoding_name("utf-32") == UTF32
    assert encoding_name(None) == UTF16
    assert encoding_name("latin-1") == UTF16


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
def test_every_line_end_the_lsp_names_ends_a_line(end):
    """LSP: "\\n", "\\r\\n" and "\\r" all end a line; a column never counts the line end."""
    text = end.join(["point a;", "// é😀", "job 😀 { }", "last"])
    table = LineTable(text)
    assert table.line_count == 4
    assert [table.line(i) for i in range(4)] == ["point a;", "// é😀", "job 😀 { }", "last"]
    offset = text.index("{")
    assert table.line_col(offset) == (3, 7)
    assert table.offset_position(offset) == types.Position(line=2, character=7)
    assert table.position_offset(types.Position(line=2, character=7)) == offset
    # past the end of a line: its end, before the line end (never between CR and LF)
    assert table.position_offset(types.Position(line=0, character=99)) == len("point a;")
    assert table.position(2, 6) == types.Position(line=1, character=6)  # the end of `// é😀`: the emoji is two units
    assert table.to_spdl(types.Position(line=1, character=6)) == (2, 6)
    assert table.end() == types.Position(line=3, character=4)


def test_mixed_line_ends_and_blank_lines():
    text = "a\r\n\r\rb\n\r\nc\r"
    table = LineTable(text)
    assert [table.line(i) for i in range(table.line_count)] == ["a", "", "", "b", "", "c", ""]
    assert table.line_col(text.index("b")) == (4, 1) and table.line_col(text.index("c")) == (6, 1)


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
def test_diagnostics_land_on_the_line_the_editor_shows(end):
    """The front end and the server count lines alike: an error on the fourth line is LSP line 3,
    whatever ends the lines (a `// comment` ends at a bare CR too)."""
    from spdl.lsp.features import diagnostic
    from spdl.lsp.project import Project, path_to_uri

    text = end.join(["// a robot below", "operation grasp;", "robot r { can grasp = 1 s; }", "job j { plan { grab } }", ""])
    project = Project()
    project.open(path_to_uri("/m.spd"), text)
    analysis = project.analysis("/m.spd")
    assert analysis is not None
    (d,) = [d for d in analysis.compilation.diagnostics if d.is_error]
    assert d.code == "E101"
    lsp = diagnostic(d, analysis.lines("/m.spd"), project.uri, analysis)
    assert lsp.range.start == types.Position(line=3, character=15)
    assert analysis.lines("/m.spd").slice(d.span) == "grab"
