from spdl.lang import ast
from spdl.lang.parser import keywords, parse


def _diag(text):
    _, diagnostics = parse(text, "t.spd")
    return diagnostics


def test_parses_every_statement_kind():
    text = """
    model m { unit time = s; tick = 1 s; }
    include "other.spd";
    param n = 2;
    operation a, b;
    point p { at = (0, 0); }
    robot r[1] { can a = normal(1, 0.1) s, major(0.1); }
    job j { at = p; plan x { a by r[1], b } }
    precedence j -> [k, l] -> m;
    continuity j -> k on a;
    distance p <-> q = 3 m;
    state { r[1].down = true; }
    for i in 0..=n { if i > 0 { param y = i; } else { param z = 1; } }
    """
    file, diagnostics = parse(text, "t.spd")
    assert diagnostics == []
    kinds = [type(s).__name__ for s in file.statements]
    assert kinds == ["ModelDecl", "Include", "Param", "OperationDecl", "Decl", "Decl", "Decl", "Precedence",
                     "Continuity", "Distance", "State", "For"]
    robot = file.statements[5]
    assert isinstance(robot, ast.Decl) and robot.name.name == "r" and len(robot.name.indices) == 1
    loop = file.statements[-1]
    assert isinstance(loop, ast.For) and loop.iterable.inclusive


def test_spans_are_one_based_with_exclusive_end():
    file, _ = parse("param abc = 1;", "t.spd")
    param = file.statements[0]
    assert (param.name_span.line, param.name_span.column, param.name_span.end_column) == (1, 7, 10)


def test_missing_semicolon_points_after_previous_token():
    (d,) = _diag("param x = 3\nparam y = 4;")
    assert d.code == "E001" and d.message == "expected `;`"
    assert (d.span.line, d.span.column) == (1, 12)


def test_errors_in_several_statements_are_all_reported():
    diagnostics = _diag("param a = ;\npoint p { at = (0, 0); }\nparam b = 1 +;\n")
    assert [d.span.line for d in diagnostics] == [1, 3]


def test_recovery_keeps_the_rest_of_the_file():
    file, diagnostics = parse("point p { at = (0, 0) @ }\npoint q { at = (1, 0); }\n", "t.spd")
    assert [d.code for d in diagnostics] == ["E002"]
    assert [s.name.name for s in file.statements] == ["q"]


def test_expected_tokens_are_words_not_terminal_names():
    (d,) = _diag("precedence a -> ;")
    assert "a name" in d.message and "NAME" not in d.message


def test_reserved_word_as_name():
    (d,) = _diag("point job { at = (0, 0); }")
    assert d.code == "E103" and "`job`" in d.message


def test_unclosed_brace_is_reported_at_the_brace():
    diagnostics = _diag("robot r {\n  speed = 1;\n\njob k { plan { a } }\n")
    assert diagnostics[0].code == "E001" and diagnostics[0].span.line == 1 and "never closed" in diagnostics[0].message


def test_unterminated_comment_and_string():
    assert [d.code for d in _diag("param x = 1;\n/* open")] == ["E003"]
    assert [d.code for d in _diag('param x = "abc\n;')] == ["E003"]


def test_deep_nesting_is_refused_not_crashing():
    assert _diag("param x = " + "(" * 500 + "1" + ")" * 500 + ";")[0].code == "E004"
    assert _diag("param x = " + "-" * 5000 + "1;")[0].code == "E004"
    assert _diag("param x = " + "1 + " * 5000 + "1;")[0].code == "E004"


def test_comments_are_collected():
    file, _ = parse("/// doc\npoint p { at = (0, 0); } // tail\n/* block */", "t.spd")
    assert [c.text for c in file.comments] == ["/// doc", "// tail", "/* block */"]
    assert file.comments[0].is_doc and not file.comments[1].is_doc


def test_unit_words_do_not_swallow_keywords():
    file, diagnostics = parse("param x = 3\nparam y = 4;", "t.spd")
    assert diagnostics[0].message == "expected `;`"


def test_keywords_include_declarations():
    words = keywords()
    for w in ("robot", "job", "precedence", "continuity", "plan", "can", "by", "on", "for", "include"):
        assert w in words
