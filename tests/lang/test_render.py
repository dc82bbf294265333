"""Rendering diagnostics: text (carets under the span), json, sarif, github."""

from __future__ import annotations

import io
import json

import pytest

import spdl
from spdl.diagnostics import CODES, Diagnostic, Severity, Span
from spdl.lang import render

BAD = "robot r { speed = 1 m/s; can grasp = 3 s; }\n"


@pytest.fixture(autouse=True)
def _no_colour_environment(monkeypatch):
    """Colour decisions must not depend on the environment the tests run in."""
    for name in ("NO_COLOR", "FORCE_COLOR"):
        monkeypatch.delenv(name, raising=False)


def compiled(text: str, name: str = "t.spd") -> list[Diagnostic]:
    return spdl.compile_source(text, name).diagnostics


def caret_row(output: str) -> str:
    (row,) = [line for line in output.splitlines() if "^" in line]
    return row


# ------------------------------------------------------------------------ text
def test_text_shape_of_a_real_diagnostic():
    (d,) = compiled(BAD)
    out = render.render_text([d], {"t.spd": BAD})
    lines = out.splitlines()
    assert lines[0] == "error[E101]: unknown operation `grasp`"
    assert lines[1] == " --> t.spd:1:30"
    assert lines[2] == "  |"
    assert lines[3] == "1 | " + BAD.rstrip("\n")
    assert lines[4] == "  | " + " " * 29 + "^^^^^"
    assert lines[5] == "  = help: declare it: `operation grasp;`"
    assert lines[6] == ""
    assert lines[7] == "1 error"
    assert len(lines) == 8


def test_carets_sit_under_the_span():
    (d,) = compiled(BAD)
    out = render.render_text([d], {"t.spd": BAD})
    source_row = next(line for line in out.splitlines() if line.startswith("1 | "))
    row = caret_row(out)
    start = row.index("^")
    assert source_row[start : start + row.count("^")] == "grasp"


def test_the_gutter_grows_with_the_line_number():
    text = "\n" * 11 + "    plan { grasp by gripr }\n"
    d = Diagnostic("E101", "unknown robot `gripr`", Span("x.spd", 12, 21, 12, 26),
                   notes=["robots: gripper"], help="did you mean `gripper`?")
    out = render.render_text([d], {"x.spd": text}, show_summary=False)
    assert out.splitlines() == [
        "error[E101]: unknown robot `gripr`",
        "  --> x.spd:12:21",
        "   |",
        "12 |     plan { grasp by gripr }",
        "   |                     ^^^^^",
        "   = note: robots: gripper",
        "   = help: did you mean `gripper`?",
    ]


def test_multi_line_span_marks_to_the_end_of_its_first_line():
    text = "job j {\n  plan { a }\n}\n"
    d = Diagnostic("E406", "job `j` has no plan", Span("t.spd", 1, 5, 3, 2))
    row = caret_row(render.render_text([d], {"t.spd": text}))
    assert row == "  | " + " " * 4 + "^^^"


def test_span_past_the_end_of_the_line_gets_one_caret_after_the_text():
    text = "robot r {"
    d = Diagnostic("E001", "unexpected end of file", Span("t.spd", 1, len(text) + 1, 1, len(text) + 2))
    row = caret_row(render.render_text([d], {"t.spd": text}))
    assert row == "  | " + " " * len(text) + "^"


def test_empty_span_still_gets_one_caret():
    d = Diagnostic("E001", "x", Span("t.spd", 1, 3, 1, 3))
    assert caret_row(render.render_text([d], {"t.spd": "abcdef"})) == "  |   ^"


def test_tabs_are_expanded_the_same_way_in_the_line_and_under_it():
    text = "\tab\tcd"
    d = Diagnostic("E001", "x", Span("t.spd", 1, 5, 1, 7))  # "cd"
    out = render.render_text([d], {"t.spd": text})
    source_row = next(line for line in out.splitlines() if line.startswith("1 | "))
    row = caret_row(out)
    assert "\t" not in out
    assert source_row[row.index("^") :] == "cd"


def test_wide_characters_are_counted_in_cells():
    text = "漢字 x"
    d = Diagnostic("E001", "x", Span("t.spd", 1, 4, 1, 5))
    row = caret_row(render.render_text([d], {"t.spd": text}))
    assert row == "  | " + " " * 5 + "^"


def test_crlf_sources_and_line_numbers_count_newlines_only():
    text = "a\r\nb\x0cc\r\nxyz\r\n"  # \x0c is not a line break for the lexer
    d = Diagnostic("E001", "x", Span("t.spd", 3, 2, 3, 3))
    out = render.render_text([d], {"t.spd": text})
    assert "3 | xyz" in out.splitlines()
    assert "\r" not in out


def test_a_diagnostic_without_span_prints_its_header():
    d = Diagnostic("E501", "file not found: nope.spd")
    assert render.render_text([d]) == "error[E501]: file not found: nope.spd\n\n1 error\n"
    assert render.render_text([d], show_summary=False) == "error[E501]: file not found: nope.spd\n"


def test_unknown_source_prints_the_location_only():
    d = Diagnostic("E101", "unknown", Span("other.spd", 3, 1, 3, 2))
    assert render.render_text([d], {}, show_summary=False).splitlines() == [
        "error[E101]: unknown", " --> other.spd:3:1"]


def test_line_outside_the_source_prints_the_location_only():
    d = Diagnostic("E101", "unknown", Span("t.spd", 30, 1, 30, 2))
    assert render.render_text([d], {"t.spd": "one line"}, show_summary=False).count("\n") == 2


def test_warnings_and_summary():
    w = Diagnostic("W001", "parameter `x` is never used", Span("t.spd", 1, 7, 1, 8), Severity.WARNING)
    e = Diagnostic("E101", "unknown", None)
    out = render.render_text([e, e, w], {"t.spd": "param x = 1;"})
    assert "warning[W001]: parameter `x` is never used" in out
    assert out.endswith("\n2 errors, 1 warning\n")
    assert render.summary([w]) == "1 warning"
    assert render.summary([w, w]) == "2 warnings"
    assert render.summary([]) == ""


def test_a_clean_run_renders_nothing():
    assert render.render_text([], {}) == ""


def test_markup_and_control_characters_are_not_interpreted():
    d = Diagnostic("E108", "bad [bold red]value[/] :smile: \x1b[2J here", Span("t.spd", 1, 1, 1, 2),
                   notes=["[link=x]n[/link]"])
    out = render.render_text([d], {"t.spd": "x\x1b[31m y"}, color=True)
    assert "[bold red]value[/] :smile:" in out
    assert "[link=x]n[/link]" in out
    assert "\x1b[2J" not in out and "\x1b[31m y" not in out


def test_colour_only_when_asked_or_on_a_terminal():
    (d,) = compiled(BAD)
    plain = render.render_text([d], {"t.spd": BAD})
    assert "\x1b[" not in plain
    coloured = render.render_text([d], {"t.spd": BAD}, color=True)
    assert "\x1b[" in coloured

    stream = io.StringIO()  # not a terminal
    render.print_text([d], {"t.spd": BAD}, stream)
    assert stream.getvalue() == plain

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    render.print_text([d], {"t.spd": BAD}, tty)
    assert "\x1b[" in tty.getvalue()


def test_colour_environment_variables(monkeypatch):
    (d,) = compiled(BAD)
    monkeypatch.setenv("FORCE_COLOR", "1")
    stream = io.StringIO()
    render.print_text([d], {"t.spd": BAD}, stream)
    assert "\x1b[" in stream.getvalue()
    monkeypatch.setenv("NO_COLOR", "1")
    stream = io.StringIO()
    render.print_text([d], {"t.spd": BAD}, stream)
    assert "\x1b[" not in stream.getvalue()
    stream = io.StringIO()
    render.print_text([d], {"t.spd": BAD}, stream, color=True)  # an explicit choice wins
    assert "\x1b[" in stream.getvalue()


def test_long_lines_are_not_wrapped():
    text = "param x = " + "1 + " * 60 + "y;"
    d = Diagnostic("E101", "unknown name `y` " + "very long message " * 10, Span("t.spd", 1, len(text) - 1, 1, len(text)))
    out = render.render_text([d], {"t.spd": text})
    assert "1 | " + text in out.splitlines()


# ------------------------------------------------------------------------ json
def test_json_is_a_list_of_to_dict():
    diagnostics = compiled(BAD) + [Diagnostic("E501", "file not found: x")]
    data = json.loads(render.render_json(diagnostics))
    assert data == [d.to_dict() for d in diagnostics]
    assert json.loads(render.render_json([])) == []


# ----------------------------------------------------------------------- sarif
def test_sarif_shape():
    w = Diagnostic("W001", "never used", Span("dir/my file.spd", 2, 3, 2, 6), Severity.WARNING)
    diagnostics = compiled(BAD) + [w, Diagnostic("E501", "file not found: x")]
    log = json.loads(render.render_sarif(diagnostics))
    assert log["version"] == "2.1.0"
    assert "sarif-2.1.0" in log["$schema"]
    (run,) = log["runs"]
    driver = run["tool"]["driver"]
    assert driver["name"] == "spdl"
    assert driver["version"] == spdl.__version__
    rules = driver["rules"]
    assert [r["id"] for r in rules][: len(CODES)] == list(CODES)
    assert all(r["shortDescription"]["text"] == CODES[r["id"]] for r in rules)
    results = run["results"]
    assert [r["ruleId"] for r in results] == ["E101", "W001", "E501"]
    assert [r["level"] for r in results] == ["error", "warning", "error"]
    for r in results:
        assert rules[r["ruleIndex"]]["id"] == r["ruleId"]
    first = results[0]
    assert first["message"]["text"].startswith("unknown operation `grasp`")
    location = first["locations"][0]["physicalLocation"]
    assert location["artifactLocation"]["uri"] == "t.spd"
    assert location["region"] == {"startLine": 1, "startColumn": 30, "endLine": 1, "endColumn": 35}
    assert results[1]["locations"][0]["physicalLocation"]["artifactLocation"]["uri"] == "dir/my%20file.spd"
    assert "locations" not in results[2]


def test_sarif_unknown_code_gets_a_rule():
    log = render.sarif_log([Diagnostic("X999", "odd")])
    rules = log["runs"][0]["tool"]["driver"]["rules"]
    result = log["runs"][0]["results"][0]
    assert rules[result["ruleIndex"]]["id"] == "X999"


def test_sarif_absolute_path_is_a_file_uri(tmp_path):
    path = str(tmp_path / "a.spd")
    log = render.sarif_log([Diagnostic("E101", "x", Span(path, 1, 1, 1, 2))])
    uri = log["runs"][0]["results"][0]["locations"][0]["physicalLocation"]["artifactLocation"]["uri"]
    assert uri.startswith("file:///")


# ---------------------------------------------------------------------- github
def test_github_command():
    (d,) = compiled(BAD)
    assert render.render_github([d]) == (
        "::error file=t.spd,line=1,col=30,endLine=1,endColumn=34,title=E101::"
        "unknown operation `grasp`%0Ahelp: declare it: `operation grasp;`\n"
    )


def test_github_escaping():
    d = Diagnostic("W001", "100% bad\r\nreally: yes, truly", Span("a,b:c%.spd", 2, 1, 4, 3), Severity.WARNING)
    line = render.github_command(d)
    assert line == "::warning file=a%2Cb%3Ac%25.spd,line=2,endLine=4,title=W001::100%25 bad%0D%0Areally: yes, truly"
    assert render.github_command(Diagnostic("E501", "file not found: x")) == "::error title=E501::file not found: x"


def test_render_dispatch():
    (d,) = compiled(BAD)
    for fmt in render.FORMATS:
        assert render.render([d], fmt, {"t.spd": BAD})
    with pytest.raises(ValueError):
        render.render([d], "xml")
