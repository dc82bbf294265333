"""Issue 20's front-end cases that need generated input or the Python API (the rest are goldens in
examples/bad): what the eye sees is what the parser sees, one mistake one diagnostic, the API's types."""

from __future__ import annotations

import pytest

import spdl
from spdl.diagnostics import Severity

README = """operation grasp, weld;
point storage { at = (0, 0); }
point build { at = (10, 0); }
component post { start = storage; goal = build; }
joint seam { at = build; joins = [post]; }
robot gripper { at = storage; speed = 1 m/s; can grasp = normal(4, 0.5) s; }
robot welder { at = build; speed = 0.5 m/s; can weld = 5 s, major(0.02); }
job move_post { move = post; plan { grasp } }
job weld_post { affix = seam; plan { grasp, weld } }
precedence move_post -> weld_post;
continuity move_post -> weld_post on grasp;
"""


def codes(text: str) -> list[str]:
    return [d.code for d in spdl.check(text)]


def test_the_readme_model_is_clean():
    assert codes(README) == []


# ---------------------------------------------------------------- line ends


def test_a_bare_cr_ends_a_line_comment():
    hidden = "operation a; // x\rrobot w { can a = 1 s; }\rjob j { plan { a } }\r"
    assert codes(hidden) == []  # `robot w` is code, as every editor shows it
    assert spdl.loads(hidden).robots[0].name == "w"


def test_positions_count_a_bare_cr_as_a_line_break():
    text = "operation a;\rrobot r { can a = 1 s; }\r\rjob j { plan { b } }\r"
    [d] = spdl.check(text)
    assert (d.code, d.span.line, d.span.column) == ("E101", 4, 16)


def test_crlf_is_one_line_break():
    [d] = spdl.check("operation a;\r\nrobot r { can a = 1 s; }\r\n\r\njob j { plan { b } }\r\n")
    assert (d.span.line, d.span.column) == (4, 16)


def test_a_cr_only_file_renders_the_right_line():
    from spdl.lang.render import render_text

    text = "operation a;\rjob j { plan { b } }\r"
    out = render_text(spdl.check(text, filename="m.spd"), {"m.spd": text}, color=False)
    assert "2 | job j { plan { b } }" in out


# ---------------------------------------------------------------- Trojan source


@pytest.mark.parametrize("char", ["\u202e", "\u2066", "\u2069", "\u200f", "\u061c"])
@pytest.mark.parametrize("where", ["// {c} comment", '"a{c}b"', "/* {c} */"])
def test_bidirectional_controls_are_warned_where_they_stand(char, where):
    piece = where.format(c=char)
    value = piece if piece.startswith('"') else '"x"'
    comment = "" if piece.startswith('"') else piece
    text = f"operation a;\nrobot r {{ type = {value}; can a = 1 s; }} {comment}\njob j {{ plan {{ a }} }}\n"
    [d] = spdl.check(text)
    assert d.code == "W006" and d.severity is Severity.WARNING
    assert (d.span.line, d.span.column) == (2, text.split("\n")[1].index(char) + 1)
    assert f"U+{ord(char):04X}" in d.message


def test_a_bidirectional_control_in_code_is_one_diagnostic():
    assert codes("operation a;\u202e\n") == ["E002"]


def test_rendering_never_prints_a_bidirectional_control():
    from spdl.lang.render import render_text

    text = 'operation a; // \u202e x\n'
    out = render_text(spdl.check(text, filename="m.spd"), {"m.spd": text}, color=False)
    assert "\u202e" not in out and "W006" in out


# ---------------------------------------------------------------- one mistake, one diagnostic


def test_an_extra_brace_at_the_end_of_the_file_is_removed():
    text = README.replace("continuity move_post -> weld_post on grasp;\n", "") + "job last {{ plan { grasp } }\n"
    [d] = spdl.check(text)
    assert (d.code, d.help) == ("E001", "remove this `{`") and d.span.column == 11


def test_a_missing_brace_still_says_add_it():
    text = README.replace("job move_post { move = post; plan { grasp } }", "job move_post { move = post; plan { grasp }")
    [d] = spdl.check(text)
    assert d.message == "this `{` is never closed" and d.help == "add `}` at the end of the block"


def test_a_broken_parameter_is_not_reported_again_where_it_is_used():
    text = "param n = 2 +;\noperation a;\nrobot r { can a = n s; }\njob j { plan { a } }\n"
    assert codes(text) == ["E001"]


def test_declarations_inside_a_dropped_loop_count_as_declared():
    text = "operation a;\nrobot r { can a = 1 s; }\nfor i in 0..3 { job j[i] { plan { a } weight = ; } }\nprecedence j[0] -> j[1];\n"
    assert codes(text) == ["E001"]


def test_a_name_declared_nowhere_is_still_unknown():
    text = README.replace("component post { start = storage; goal = build; }",
                          "component post { weight = 2 kg +; start = storage; goal = build; }")
    text += "job other { move = postt; plan { grasp } }\n"
    assert codes(text) == ["E001", "E101"]


@pytest.mark.parametrize("typo, keyword", [
    ("robt gripper { can grasp = 1 s; }", "robot"),
    ("jb move { plan { grasp } }", "job"),
    ("opration weld;", "operation"),
    ("parm n = 1;", "param"),
    ("precedense a -> b;", "precedence"),
    ("incldue \"x.spd\";", "include"),
])
def test_a_misspelt_statement_keyword_gets_a_did_you_mean(typo, keyword):
    diagnostics = spdl.check("operation grasp;\n" + typo + "\n")
    assert diagnostics[0].code == "E001" and diagnostics[0].help == f"did you mean `{keyword}`?"


# ---------------------------------------------------------------- the Python API's arguments


@pytest.mark.parametrize("call", [
    lambda: spdl.loads(None), lambda: spdl.check(None), lambda: spdl.check(12345), lambda: spdl.load(None),
    lambda: spdl.load(b"x.spd"), lambda: spdl.check("", include_path="shared"), lambda: spdl.check("", max_bytes="1"),
    lambda: spdl.loads("", filename=3),
])
def test_a_wrong_type_is_a_type_error_that_names_the_parameter(call):
    with pytest.raises(TypeError, match=r"spdl\.\w+\(\): `(text|source|path|include_path|max_bytes|filename)`"):
        call()


def test_bytes_are_utf8_text():
    data = "/// é\noperation a;\nrobot r { can a = 1 s; }\njob j { plan { a } }\n".encode()
    assert spdl.check(data) == []
    assert spdl.loads(data).jobs[0].name == "j"
    assert spdl.loads(b"\xef\xbb\xbf" + data).jobs[0].name == "j"  # a BOM is dropped


def test_invalid_utf8_bytes_are_a_located_diagnostic():
    [d] = spdl.check(b"operation a;\n// caf\xe9\n")
    assert d.code == "E501" and (d.span.line, d.span.column) == (2, 7)
    with pytest.raises(spdl.SpdlError) as raised:
        spdl.loads(b"operation a;\n\xff")
    assert raised.value.diagnostics[0].span.line == 2


# ---------------------------------------------------------------- values as written


@pytest.mark.parametrize("value, said", [("energy(-10 kJ)", "-10 kJ"), ("energy(-2 Wh)", "-2 Wh")])
def test_a_value_is_said_in_the_unit_it_was_written_in(value, said):
    [d] = spdl.check(f"operation a;\nrobot r {{ can a = 1 s, {value}; }}\njob j {{ plan {{ a }} }}\n")
    assert d.code == "E108" and d.message.endswith(f"found {said}")


def test_a_distribution_parameter_is_said_in_its_unit():
    [d] = spdl.check("operation a;\nrobot r { can a = normal(4, -0.5) min; }\njob j { plan { a } }\n")
    assert d.code == "E301" and d.message.endswith("found -0.5 min")
    [d] = spdl.check("operation a;\nrobot r { can a = uniform(5, 2) min; }\njob j { plan { a } }\n")
    assert d.message.endswith("found 5 min > 2 min")


def test_a_negative_release_is_said_as_written():
    [d] = spdl.check("operation a;\nrobot r { can a = 1 s; }\njob j { plan { a } release = -1 h; }\n")
    assert d.message == "`release` must not be negative, found -1 h"
