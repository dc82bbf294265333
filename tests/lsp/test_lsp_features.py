"""The features in process: the project's roots, the index, completion contexts, hover, rename."""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

import pytest

pytest.importorskip("pygls")

from lsprotocol import types  # noqa: E402

from spdl.lsp import completion, features, hover  # noqa: E402
from spdl.lsp.project import Project, path_to_uri, uri_to_path  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TRUSS = str(ROOT / "examples" / "truss.spd")
COMMON = str(ROOT / "examples" / "include" / "truss_common.spd")


def find(text: str, needle: str, nth: int = 0) -> tuple[int, int]:
    """1-based line and column of the ``nth`` ``needle``."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    line = text.count("\n", 0, at) + 1
    return line, at - (text.rfind("\n", 0, at) + 1) + 1


@pytest.fixture(scope="module")
def truss():
    project = Project()
    project.open(path_to_uri(TRUSS), Path(TRUSS).read_text(encoding="utf-8"))
    analysis = project.analysis(TRUSS)
    assert analysis is not None and analysis.compilation.ok
    return project, analysis


def test_uris_and_paths(tmp_path):
    path = str(tmp_path / "a b.spd")
    assert uri_to_path(path_to_uri(path)) == os.path.normpath(path)
    # a non-file URI is a pseudo-file named <uri> (the front end neither normalises nor reads relative to it)
    for uri in ("untitled:Untitled-1", "vscode-vfs://github/o/r/m.spd"):
        assert uri_to_path(uri) == f"<{uri}>"
        assert path_to_uri(uri_to_path(uri)) == uri
    assert path_to_uri("untitled:Untitled-1") == "untitled:Untitled-1"
    assert path_to_uri("<-D n>") == "<-D n>"  # another pseudo-file stays as it is


def test_an_untitled_buffer_is_checked():
    project = Project()
    project.open("untitled:Untitled-1", "operation grasp;\njob j { plan { grab } }\n")
    assert project.refresh() == {"<untitled:Untitled-1>"}
    ((path, (_, diagnostics)),) = project.diagnostics().items()
    assert path == "<untitled:Untitled-1>" and [d.code for d in diagnostics] == ["E101"]
    assert project.uri(path) == "untitled:Untitled-1"


def test_an_open_include_belongs_to_the_file_that_includes_it():
    project = Project()
    project.open(path_to_uri(COMMON), Path(COMMON).read_text(encoding="utf-8"))
    project.refresh()
    assert set(project.analyses) == {COMMON}
    assert [d.code for d in project.diagnostics()[COMMON][1]] == ["W001"] * 5  # alone: unused operations
    project.open(path_to_uri(TRUSS), Path(TRUSS).read_text(encoding="utf-8"))
    project.refresh()
    assert set(project.analyses) == {TRUSS}
    assert project.diagnostics()[COMMON][1] == []
    assert project.analysis(COMMON).root == TRUSS
    project.close(path_to_uri(TRUSS))
    project.refresh()
    assert set(project.analyses) == {COMMON}


def test_definitions_of_families(truss):
    _, a = truss
    text = a.text(TRUSS)
    uri = path_to_uri
    # `move = vert[0]`: the literal index picks the statement that declares vert[0]
    line, column = find(text, "move = vert[0]")
    (loc,) = features.definition(a, TRUSS, line, column + 7, uri)
    assert loc.range.start.line + 1 == find(text, "component vert[0]")[0]
    # `move = vert[i + 1]`: either statement of the family
    line, column = find(text, "move = vert[i + 1]")
    locs = features.definition(a, TRUSS, line, column + 7, uri)
    assert sorted(x.range.start.line + 1 for x in locs) == [find(text, "component vert[0]")[0], find(text, "component vert[i + 1]")[0]]
    # a loop variable resolves to its own loop
    line, column = find(text, "at = inner[i]")
    (loc,) = features.definition(a, TRUSS, line, column + len("at = inner["), uri)
    assert loc.range.start.line + 1 == find(text, "for i in 0..=bays {", 1)[0]


def test_labels_are_not_references(truss):
    _, a = truss
    common = a.text(COMMON)
    line, column = find(common, "robot welder")
    edit = features.rename(a, COMMON, line, column + 6, "torch", path_to_uri)
    edits = edit.changes[path_to_uri(COMMON)]
    assert len(edits) == 1  # the declaration: `type = welder;` is a robot type, not a use
    # and `by type(manipulator)` names no robot either
    text = a.text(TRUSS)
    line, column = find(text, "type(manipulator)")
    assert a.index.key_at(TRUSS, line, column + 5) is None


def test_references_of_a_parameter(truss):
    _, a = truss
    text = a.text(TRUSS)
    line, column = find(text, "param bays")
    refs = features.references(a, TRUSS, line, column + 6, path_to_uri)
    code = "\n".join(row.split("//")[0] for row in text.split("\n"))
    assert len(refs) == len(re.findall(r"\bbays\b", code)) == 14
    # the `a` of one loop is not the `a0` of another, nor the `a` of the loop above
    line, column = find(text, "param a =")
    assert len(features.references(a, TRUSS, line, column + 6, path_to_uri)) == 5


def test_rename_refusals(truss):
    _, a = truss
    text = a.text(TRUSS)
    line, column = find(text, "param depth")
    for bad, why in (("for", "reserved"), ("true", "reserved"), ("1x", "not a valid name"), ("", "not a valid name"),
                     ("r_in", "already")):
        with pytest.raises(features.RenameRefused, match=why):
            features.rename(a, TRUSS, line, column + 6, bad, path_to_uri)
    with pytest.raises(features.RenameRefused, match="no declared name"):
        features.rename(a, TRUSS, 1, 1, "x", path_to_uri)
    assert features.prepare_rename(a, TRUSS, 1, 1) is None


def test_hover_on_truss(truss):
    _, a = truss
    text = a.text(TRUSS)
    line, column = find(text, "robots = [walker]")
    value = hover.hover(a, TRUSS, line, column + 11).contents.value
    assert "robot walker" in value and "| `transport` | normal(120, 18) s | 120 s |" in value
    line, column = find(text, "job move_diag[i]")
    value = hover.hover(a, TRUSS, line, column + 5).contents.value
    assert "*8 instances*" in value and "`move_diag[0]`" in value and "**continuity**" in value
    line, column = find(text, "param r_out")
    assert "= `22`" in hover.hover(a, TRUSS, line, column + 6).contents.value
    line, column = find(text, "deadline = 4 h")
    assert "job property" in hover.hover(a, TRUSS, line, column).contents.value
    assert hover.hover(a, TRUSS, 1, 1) is None  # a comment


def test_diagnostic_notes_become_related_information(tmp_path):
    source = (ROOT / "examples" / "bad" / "E102_duplicate_name.spd").read_text(encoding="utf-8")
    path = str(tmp_path / "dup.spd")
    project = Project()
    project.open(path_to_uri(path), source)
    project.refresh()
    analysis, diagnostics = project.diagnostics()[path]
    (d,) = [features.diagnostic(x, analysis.lines(path), project.uri, analysis) for x in diagnostics]
    assert d.code == "E102" and d.message.startswith("robot `r` is declared twice\nnote: first declared at ")
    (related,) = d.related_information
    assert related.location.uri == path_to_uri(path)
    assert (related.location.range.start.line, related.location.range.start.character, related.location.range.end.character) == (2, 6, 7)


CONTEXTS = [
    ("", {"robot", "job", "param", "for", "include"}, {"else", "grasp"}),
    ("if x { }\n", {"else", "robot"}, set()),
    ("precedence [a, ", {"fix_in", "move_vert"}, {"sqrt", "grasp"}),
    ("continuity a -> b ", {"on"}, {"grasp"}),
    ("distance depot <-> ", {"depot", "inner"}, {"walker"}),
    ("model { ", {"unit", "tick", "metric", "objective"}, set()),
    ("model { unit ", {"time", "distance", "energy", "mass"}, set()),
    ("model { metric = ", {"euclidean", "manhattan"}, set()),
    ("model { objective = [makespan, ", {"weighted_completion", "travel"}, {"sqrt"}),
    ("state { ", {"walker", "vert", "fix_in"}, {"depot", "grasp"}),
    ("state { walker.", {"at", "energy", "down"}, {"done", "joined"}),
    ("state { fix_in[0].", {"done"}, {"at"}),
    ("job j { robots = [type(", {"manipulator", "walker", "welder", "bolter"}, {"arm"}),
    ("job j { robots = [", {"arm", "walker", "type"}, {"grasp"}),
    ("robot r { speed = 5 ", {"m", "s", "kWh"}, {"grasp"}),
    ("robot r { type = x; at = depot; ", {"speed", "can", "reach"}, {"type", "at", "plan"}),
    ("job j { plan ferry { transport, grasp ", {"by"}, set()),
    ("scenario s { mix = {", set(), {"grasp"}),
    ("for k in 0..3 { param zz = 2; job q { weight = ", {"k", "zz", "bays", "sqrt", "pi"}, {"i", "a0"}),
    ("for k in ", {"bays", "sqrt"}, set()),
    ('include "', set(), {"robot"}),
    ("/* open comment ", set(), {"robot"}),
    ("job j { move = vert[", {"bays", "pi"}, {"vert", "grasp"}),
]


@pytest.mark.parametrize("extra, wanted, unwanted", CONTEXTS)
def test_completion_contexts(truss, extra, wanted, unwanted):
    _, a = truss
    text = a.text(TRUSS) + "\n" + extra
    line, column = text.count("\n") + 1, len(text) - text.rfind("\n")
    labels = {i.label for i in completion.complete(a, TRUSS, text, len(text), line, column)}
    assert wanted <= labels, wanted - labels
    assert not (unwanted & labels), unwanted & labels
    if not wanted:
        assert labels == set() or extra.startswith("scenario")


def test_completion_items_say_what_they_are(truss):
    _, a = truss
    text = a.text(TRUSS) + "\njob j { move = "
    items = {i.label: i for i in completion.complete(a, TRUSS, text, len(text), text.count("\n") + 1, 16)}
    assert items["vert"].detail == "component vert[…]" and items["vert"].kind == types.CompletionItemKind.Struct
    assert items["bays"].detail == "param" and items["bays"].sort_text > items["vert"].sort_text


def test_symbols_of_loops_and_branches(truss):
    _, a = truss
    symbols = features.document_symbols(a, TRUSS)
    names = [s.name for s in symbols]
    assert names[0] == "model truss" and 'include "include/truss_common.spd"' in names and "bays" in names
    loop = next(s for s in symbols if s.name == "for i in 0..=bays" and s.children and s.children[0].name == "if i == 0")
    assert [c.name for c in loop.children] == ["if i == 0", "else"]
    assert [c.name for c in loop.children[0].children] == ["node_in[i]", "node_out[i]"]
    job = next(s for s in symbols if s.name == "inspect_tip")
    assert job.kind == types.SymbolKind.Method and [c.name for c in job.children] == ["at", "robots", "deadline", "plan"]
    common = features.document_symbols(a, COMMON)
    arm = next(s for s in common if s.name.startswith("for k")).children[0]
    assert arm.name == "arm[k]" and arm.detail == "robot" and [c.name for c in arm.children][-1] == "can grasp"


def test_document_highlights(truss):
    _, a = truss
    text = a.text(TRUSS)
    line, column = find(text, "param depth")
    highlights = features.document_highlights(a, TRUSS, line, column + 6)
    kinds = [h.kind for h in highlights]
    assert kinds.count(types.DocumentHighlightKind.Write) == 1
    assert kinds.count(types.DocumentHighlightKind.Read) == 3  # r_out and the two vertical weights


ODD = {"empty.spd": "", "comment.spd": "// only a comment\n", "open.spd": "/* never closed\nrobot r {",
       "string.spd": 'point p { type = "abc', "unicode.spd": "// é😀\nrobot é { }\n", "crlf.spd": "operation g;\r\njob j { plan { g } }\r\n"}


def _every_position(path: str, text: str, complete_every: int = 1) -> int:
    project = Project()
    project.open(path_to_uri(path), text)
    a = project.analysis(path)
    features.document_symbols(a, path)
    features.formatting(text, path, a.lines(path))
    count = 0
    for line in range(1, text.count("\n") + 3):
        row = a.lines(path).line(line - 1)
        for column in sorted({m.start() + 1 for m in re.finditer(r"\S+", row)} | {len(row) + 1, len(row) + 5}):
            count += 1
            hover.hover(a, path, line, column)
            features.definition(a, path, line, column, project.uri)
            features.references(a, path, line, column, project.uri)
            features.document_highlights(a, path, line, column)
            features.prepare_rename(a, path, line, column)
            with contextlib.suppress(features.RenameRefused):
                features.rename(a, path, line, column, "renamed", project.uri)
            if count % complete_every == 0:
                completion.complete(a, path, text, a.lines(path).offset(line, column), line, column)
    return count


def test_every_feature_answers_everywhere_in_the_examples(tmp_path):
    """No position of any example (the broken ones included) makes a feature raise."""
    count = 0
    for example in sorted((ROOT / "examples").glob("**/*.spd")):
        count += _every_position(str(example), example.read_text(encoding="utf-8"), 7 if "truss" in example.name else 1)
    for name, text in ODD.items():
        count += _every_position(str(tmp_path / name), text)
    assert count > 1000


def test_an_internal_error_becomes_a_diagnostic(monkeypatch, tmp_path):
    import spdl.lsp.project as project_module

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(project_module, "compile_source", broken)
    path = str(tmp_path / "x.spd")
    project = Project()
    project.open(path_to_uri(path), "operation g;\n")
    project.refresh()
    (analysis, diagnostics) = project.diagnostics()[path]
    assert [(d.code, d.message) for d in diagnostics] == [("internal", "internal error: RuntimeError: boom (please report this)")]
    assert features.document_symbols(analysis, path) == []
    assert hover.hover(analysis, path, 1, 1) is None
