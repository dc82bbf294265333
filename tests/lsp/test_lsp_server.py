"""End to end: ``python -m spdl lsp`` as a subprocess, driven by pygls's LanguageClient."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import pytest

pytest.importorskip("pygls")

from lsp_session import ROOT, apply_edits, lsp_range, run_lsp, uri_of  # noqa: E402
from lsprotocol import types  # noqa: E402
from pygls.exceptions import JsonRpcException  # noqa: E402

import spdl  # noqa: E402
from spdl.lang.format import format_source  # noqa: E402

# the `é` is one UTF-16 unit and one code point, the emoji two units and one code point
UNKNOWN_OP = "operation grasp;\nrobot r { can grasp = 1 s; }\njob j { /* é😀 */ plan { grab } }\n"
SYNTAX = "operation grasp;\nrobot r { can grasp = 1 s }\njob j { plan { grasp } }\npoint p { at = (0, 0) \n"

COMMON = """\
/// Hold a part, or weld it.
operation grasp, weld;
/// The shelf where the parts wait.
point shelf { at = (3, 4); }
for k in 0..2 {
    /// An arm.
    robot arm[k] { type = arm; at = shelf; speed = 1 m/s; can grasp = normal(4, 1) s, minor(0.1, 2 s); can weld = 5 s; }
}
"""
MAIN = """\
include "common.spd";
component part { start = shelf; goal = (0, 0); }
/// Bring the part.
job move_part { move = part; plan fetch { grasp by arm[0] } }
job weld_part { at = shelf; plan { weld } }
precedence move_part -> weld_part;
"""


def write_model(tmp_path: Path) -> tuple[Path, Path]:
    common, main = tmp_path / "common.spd", tmp_path / "main.spd"
    common.write_text(COMMON, encoding="utf-8")
    main.write_text(MAIN, encoding="utf-8")
    return main, common


def col(text: str, line: int, word: str, nth: int = 0) -> int:
    """0-based character of the ``nth`` ``word`` on 0-based ``line`` (ASCII lines)."""
    row = text.split("\n")[line]
    at = -1
    for _ in range(nth + 1):
        at = row.index(word, at + 1)
    return at


def test_diagnostics_exact_ranges_then_fixed(tmp_path):
    path = tmp_path / "a.spd"
    path.write_text(UNKNOWN_OP, encoding="utf-8")
    expected = spdl.check(path)

    async def scenario(s):
        diagnostics = await s.open(path, UNKNOWN_OP)
        assert [(d.code, d.source, d.severity) for d in diagnostics] == [("E101", "spdl", types.DiagnosticSeverity.Error)]
        d = diagnostics[0]
        # spdl says 3:25..3:29 (code points); UTF-16 puts `grab` one unit further, after the emoji's two units
        assert (expected[0].span.line, expected[0].span.column, expected[0].span.end_column) == (3, 25, 29)
        assert lsp_range(d.range) == (2, 25, 2, 29)
        assert d.message == "unknown operation `grab`\nhelp: did you mean `grasp`?"
        assert d.message.split("\n")[0] == expected[0].message

        assert await s.change(path, UNKNOWN_OP.replace("grab", "grasp")) == []
        # a save publishes again (the text on disk is not what the server checks: the buffer is)
        assert await s.save(path) == []

        # syntax errors: the parser's ranges, converted; notes and help in the message
        diagnostics = await s.change(path, SYNTAX)
        assert [(d.code, lsp_range(d.range)) for d in diagnostics] == [("E001", (1, 25, 1, 26)), ("E001", (3, 20, 3, 21))]
        assert diagnostics[0].message == "expected `;`\nnote: found `}`\nhelp: end the statement with `;`"
        assert diagnostics[1].message.startswith("unexpected end of file")
        check = spdl.check(SYNTAX, filename=str(path))
        assert [d.code for d in diagnostics] == [d.code for d in check]
        assert [d.message.split("\n")[0] for d in diagnostics] == [d.message for d in check]

        # warnings are warnings
        diagnostics = await s.change(path, "operation grasp, weld;\nrobot r { can grasp = 1 s; }\njob j { plan { grasp } }\n")
        assert [(d.code, d.severity, lsp_range(d.range)) for d in diagnostics] == [
            ("W001", types.DiagnosticSeverity.Warning, (0, 17, 0, 21))]

    session = run_lsp(scenario)
    assert session.returncode == 0


def test_open_include_gets_its_own_diagnostics_from_the_buffer(tmp_path):
    main, common = write_model(tmp_path)
    broken = COMMON.replace("speed = 1 m/s", "speed = 1 parsecs")

    async def scenario(s):
        # opened alone, the shared file is its own model: its operations are unused
        alone = await s.open(common)
        assert [(d.code, d.message) for d in alone] == [("W001", "operation `grasp` is never used by a plan"),
                                                        ("W001", "operation `weld` is never used by a plan")]
        before = s.count(uri_of(common))
        assert await s.open(main) == []
        # now it is checked as part of main.spd
        assert await s.next_diagnostics(uri_of(common), before) == []
        # an unsaved edit of the include: main.spd is recompiled from the buffer, the error lands in common.spd
        before_main = s.count(uri_of(main))
        diagnostics = await s.change(common, broken)
        assert [d.code for d in diagnostics] == ["E202"]
        line = broken.split("\n").index(next(x for x in broken.split("\n") if "parsecs" in x))
        assert lsp_range(diagnostics[0].range) == (line, col(broken, line, "parsecs"), line, col(broken, line, "parsecs") + 7)
        assert await s.next_diagnostics(uri_of(main), before_main) == []
        assert await s.change(common, COMMON) == []

    run_lsp(scenario)


def test_hover_definition_references_across_include(tmp_path):
    main, common = write_model(tmp_path)

    async def scenario(s):
        await s.open(main)
        # a robot: type, location, speed and its abilities table
        h = await s.hover(main, 3, col(MAIN, 3, "arm"))
        assert h.contents.kind == types.MarkupKind.Markdown
        text = h.contents.value
        assert "robot arm[0]" in text and "An arm." in text
        assert "**type** `arm`" in text and "`shelf` (3, 4)" in text and "1 m/s" in text
        assert "| operation | distribution | mean | failures |" in text
        assert "| `grasp` | normal(4, 1) s |" in text and "minor 10% (+2 s)" in text
        assert "| `weld` | 5 s | 5 s | none |" in text
        # a job: kind, plans with their `by`, predecessors and successors
        text = (await s.hover(main, 3, col(MAIN, 3, "move_part"))).contents.value
        assert "Bring the part." in text and "**move** `part`" in text
        assert "- `fetch`: `grasp` by `arm[0]`" in text
        assert "**before** (successors): `weld_part`" in text
        text = (await s.hover(main, 5, col(MAIN, 5, "weld_part"))).contents.value
        assert "**after** (predecessors): `move_part`" in text
        # a point: its coordinates
        text = (await s.hover(main, 1, col(MAIN, 1, "shelf"))).contents.value
        assert "point shelf" in text and "(3, 4)" in text and "The shelf where the parts wait." in text

        # definition across the include
        locations = await s.definition(main, 1, col(MAIN, 1, "shelf") + 2)
        assert [(loc.uri, lsp_range(loc.range)) for loc in locations] == [(uri_of(common), (3, 6, 3, 11))]
        locations = await s.definition(main, 3, col(MAIN, 3, "arm"))
        assert [(loc.uri, lsp_range(loc.range)) for loc in locations] == [(uri_of(common), (6, 10, 6, 13))]
        locations = await s.definition(main, 0, 12)  # the include's path
        assert [loc.uri for loc in locations] == [uri_of(common)]

        # references of an operation declared in the include: its declaration, the ability, the plan
        refs = await s.references(main, 3, col(MAIN, 3, "grasp"))
        got = sorted((loc.uri == uri_of(main), lsp_range(loc.range)) for loc in refs)
        assert got == sorted([
            (False, (1, 10, 1, 15)),
            (False, (6, col(COMMON, 6, "grasp"), 6, col(COMMON, 6, "grasp") + 5)),
            (True, (3, col(MAIN, 3, "grasp"), 3, col(MAIN, 3, "grasp") + 5)),
        ])
        refs = await s.references(main, 3, col(MAIN, 3, "grasp"), declaration=False)
        assert len(refs) == 2

    run_lsp(scenario)


def test_completion(tmp_path):
    main, _ = write_model(tmp_path)

    async def at_end(s, extra: str) -> list[str]:
        text = MAIN + extra
        await s.change(main, text)
        lines = text.split("\n")
        return sorted(i.label for i in await s.completion(main, len(lines) - 1, len(lines[-1])))

    async def scenario(s):
        await s.open(main)
        keywords = await at_end(s, "")
        assert {"robot", "job", "point", "precedence", "for", "include", "param"} <= set(keywords)
        assert "part" not in keywords
        assert {"move", "affix", "at", "robots", "deadline", "plan"} <= set(await at_end(s, "job j { "))
        robot = await at_end(s, "robot r { speed = 1 m/s; ")
        assert {"type", "at", "reach", "can"} <= set(robot) and "speed" not in robot
        moves = await at_end(s, "job j { move = ")
        assert "part" in moves and "shelf" not in moves and "arm" not in moves
        assert "shelf" in await at_end(s, "job j { at = ")
        assert await at_end(s, "job j { plan { ") == ["grasp", "weld"]
        assert await at_end(s, "job j { plan { grasp, ") == ["grasp", "weld"]
        assert {"arm", "type"} <= set(await at_end(s, "job j { plan { grasp by "))
        assert {"move_part", "weld_part"} <= set(await at_end(s, "precedence weld_part -> "))
        assert await at_end(s, "continuity move_part -> weld_part on ") == ["grasp", "weld"]
        assert await at_end(s, "robot r { can ") == ["grasp", "weld"]
        assert {"normal", "uniform", "minor", "major", "energy"} <= set(await at_end(s, "robot r { can weld = "))
        assert await at_end(s, "// a comment ") == []

    run_lsp(scenario)


def test_document_symbols_survive_a_syntax_error(tmp_path):
    path = tmp_path / "broken.spd"
    good = "operation grasp;\npoint a { at = (0, 0); }\nrobot r { at = a; can grasp = 1 s; }\njob j { at = a; plan { grasp } }\npoint b { at = (1, 1); }\n"
    broken = good.replace("robot r { at = a;", "robot r { at = ;")

    async def scenario(s):
        await s.open(path, good)
        symbols = await s.symbols(path)
        assert [(x.name, x.detail) for x in symbols] == [
            ("grasp", "operation"), ("a", "point"), ("r", "robot"), ("j", "job"), ("b", "point")]
        robot = symbols[2]
        assert robot.kind == types.SymbolKind.Class
        assert lsp_range(robot.range) == (2, 0, 2, 36) and lsp_range(robot.selection_range) == (2, 6, 2, 7)
        assert [c.name for c in robot.children] == ["at", "can grasp"]
        job = symbols[3]
        assert [c.name for c in job.children] == ["at", "plan"]
        assert [c.name for c in job.children[1].children] == ["grasp"]

        diagnostics = await s.change(path, broken)
        assert [d.code for d in diagnostics][:1] == ["E001"]
        assert [x.name for x in await s.symbols(path)] == ["grasp", "a", "j", "b"]

    run_lsp(scenario)


def test_formatting_and_rename(tmp_path):
    main, common = write_model(tmp_path)
    messy = "operation   grasp ;\npoint a{at=(0,0);}\n"

    async def scenario(s):
        loose = tmp_path / "loose.spd"
        await s.open(loose, messy)
        edits = await s.formatting(loose)
        assert len(edits) == 1 and lsp_range(edits[0].range) == (0, 0, 2, 0)
        assert edits[0].new_text == format_source(messy, str(loose)) == apply_edits(messy, edits)
        await s.change(loose, format_source(messy))
        assert list(await s.formatting(loose)) == []
        await s.change(loose, "point a {")
        assert not await s.formatting(loose)  # syntax errors: no edit

        await s.open(main)
        prepared = await s.prepare_rename(main, 1, col(MAIN, 1, "shelf"))
        assert lsp_range(prepared.range) == (1, col(MAIN, 1, "shelf"), 1, col(MAIN, 1, "shelf") + 5)
        edit = await s.rename(main, 1, col(MAIN, 1, "shelf"), "rack")
        assert set(edit.changes) == {uri_of(main), uri_of(common)}
        new_main = apply_edits(MAIN, edit.changes[uri_of(main)])
        new_common = apply_edits(COMMON, edit.changes[uri_of(common)])
        assert new_main == MAIN.replace("shelf", "rack")
        assert new_common == COMMON.replace("point shelf", "point rack").replace("at = shelf", "at = rack")
        assert "The shelf where" in new_common  # prose is not renamed
        # the renamed model is as valid as before
        (tmp_path / "common.spd").write_text(new_common, encoding="utf-8")
        assert spdl.check(new_main, filename=str(main)) == []

        # a robot family, from a use with an index
        edit = await s.rename(main, 3, col(MAIN, 3, "arm"), "gripper")
        assert apply_edits(COMMON, edit.changes[uri_of(common)]).count("robot gripper[k]") == 1
        assert "type = arm;" in apply_edits(COMMON, edit.changes[uri_of(common)])  # a label, not a use

        for bad in ("robot", "9lives", "two words", "plan"):
            with pytest.raises(JsonRpcException) as refused:
                await s.rename(main, 1, col(MAIN, 1, "shelf"), bad)
            assert "reserved word" in str(refused.value) or "not a valid name" in str(refused.value)
        with pytest.raises(JsonRpcException, match="already"):
            await s.rename(main, 3, col(MAIN, 3, "move_part"), "weld_part")

    run_lsp(scenario)


def test_latency_on_truss():
    path = ROOT / "examples" / "truss.spd"
    text = path.read_text(encoding="utf-8")
    spdl.check(path)  # warm up: the grammar is built once per process
    check_times = []
    for _ in range(5):
        start = time.perf_counter()
        assert not any(d.is_error for d in spdl.check(path))
        check_times.append(time.perf_counter() - start)
    lsp_times = []

    async def scenario(s):
        assert await s.open(path, text) == []
        for i in range(5):
            uri = uri_of(path)
            before = s.count(uri)
            start = time.perf_counter()
            s.send_change(uri, text + f"\n// edit {i}\n")
            assert await s.next_diagnostics(uri, before) == []
            lsp_times.append(time.perf_counter() - start)

    run_lsp(scenario)
    check, lsp = statistics.median(check_times), statistics.median(lsp_times)
    print(f"\nlatency on examples/truss.spd: spdl.check {check * 1000:.1f} ms (median of 5), "
          f"didChange → publishDiagnostics {lsp * 1000:.1f} ms (median of 5), ratio {lsp / check:.2f}")
    assert lsp < 10 * check + 0.5


def test_cli_help_lists_lsp(capsys):
    from spdl.cli import main

    assert main(["lsp", "--help"]) == 0
    assert "language server" in capsys.readouterr().out
