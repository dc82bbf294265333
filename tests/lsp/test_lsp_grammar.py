"""The VS Code extension's files: valid JSON, and every keyword of the grammar highlighted."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from spdl.lang.parser import RESERVED, _lark, keywords

VSCODE = Path(__file__).resolve().parents[2] / "editors" / "vscode"
KEYWORD_SCOPES = ("keyword.", "storage.", "constant.language.")


def load(name: str):
    return json.loads((VSCODE / name).read_text(encoding="utf-8"))


def rules(node):
    """Every rule of a TextMate grammar (patterns, repository, nested patterns)."""
    if isinstance(node, dict):
        if "match" in node or "begin" in node:
            yield node
        for key in ("patterns", "repository"):
            value = node.get(key)
            if isinstance(value, list):
                for item in value:
                    yield from rules(item)
            elif isinstance(value, dict):
                for item in value.values():
                    yield from rules(item)


def grammar_words() -> set[str]:
    """The keywords of the Lark grammar itself (`keywords()` and the DECL_KIND words)."""
    decl = next(t for t in _lark().terminals if t.name == "DECL_KIND")
    return set(keywords()) | set(re.findall(r"[a-z]+", decl.pattern.value))


@pytest.fixture(scope="module")
def grammar():
    return load("syntaxes/spd.tmLanguage.json")


def test_grammar_is_valid_json_with_python_compatible_regexes(grammar):
    assert grammar["scopeName"] == "source.spd"
    found = list(rules(grammar))
    assert len(found) > 20
    for rule in found:
        for key in ("match", "begin", "end"):
            if key in rule:
                re.compile(rule[key])
    for include in re.findall(r'"include": "#([a-z_]+)"', json.dumps(grammar)):
        assert include in grammar["repository"]


def test_every_keyword_of_the_lark_grammar_is_highlighted(grammar):
    words = grammar_words()
    assert {"robot", "job", "plan", "can", "by", "on", "for", "in", "if", "else", "include", "unit", "true", "false",
            "and", "or", "not", "point", "component", "joint", "template", "scenario"} <= words
    assert words <= set(RESERVED) | {"distance"}
    keyword_rules = [r for r in rules(grammar) if "match" in r and r.get("name", "").startswith(KEYWORD_SCOPES)]
    missing = [w for w in sorted(words) if not any(re.fullmatch(r["match"], w) for r in keyword_rules)]
    assert missing == []
    # a keyword inside a longer name is not highlighted
    assert not any(re.search(r["match"], "robots_in") and re.search(r["match"], "robots_in").group() in words
                   for r in keyword_rules)


def scopes_of(grammar, text: str) -> dict[str, str]:
    """A tiny TextMate-like scanner for single-line `match` rules: token → scope name."""
    flat = [r for r in rules(grammar) if "match" in r]
    out: dict[str, str] = {}
    pos = 0
    while pos < len(text):
        best = None
        for rule in flat:
            m = re.compile(rule["match"]).search(text, pos)
            if m and m.end() > m.start() and (best is None or m.start() < best[0].start()):
                best = (m, rule)
        if best is None:
            break
        m, rule = best
        if "name" in rule:
            out[m.group()] = rule["name"]
        for group, capture in rule.get("captures", {}).items():
            if m.group(int(group)):
                out[m.group(int(group))] = capture["name"]
        pos = m.end()
    return out


def test_highlighting_of_a_line(grammar):
    got = scopes_of(grammar, "robot arm { can grasp = normal(45, 8) s, minor(0.05, 20 s); speed = 0.1 m/s; }")
    assert got["robot"].startswith("storage.type") and got["arm"].startswith("entity.name")
    assert got["can"].startswith("keyword") and got["grasp"].startswith("entity.name.function")
    assert got["normal"].startswith("support.function") and got["minor"].startswith("support.function")
    assert got["0.1"] == "constant.numeric.spd" and got["m/s"] == "keyword.other.unit.spd"
    assert got["s"] == "keyword.other.unit.spd"
    assert got["speed"] == "variable.other.property.spd"
    got = scopes_of(grammar, "for i in 0..=bays { if i == 0 and not done { } else { } }")
    assert got["for"].startswith("keyword.control") and got["in"].startswith("keyword.control")
    assert got["0"] == "constant.numeric.spd" and "bays" not in got  # `0..=bays`: no unit
    assert got["and"] == got["not"] == "keyword.operator.logical.spd"
    comments = {r["name"]: r for r in rules(grammar) if r.get("name", "").startswith("comment")}
    doc = re.compile(comments["comment.line.documentation.spd"]["match"])
    assert doc.match("/// a doc comment") and not doc.match("//// a plain one") and not doc.match("// plain")


def test_extension_manifest():
    package = load("package.json")
    assert package["main"] == "./extension.js" and (VSCODE / "extension.js").is_file()
    assert "vscode-languageclient" in package["dependencies"]
    language = package["contributes"]["languages"][0]
    assert language["id"] == "spd" and language["extensions"] == [".spd"]
    assert (VSCODE / language["configuration"]).is_file()
    grammar = package["contributes"]["grammars"][0]
    assert grammar["language"] == "spd" and grammar["scopeName"] == "source.spd" and (VSCODE / grammar["path"]).is_file()
    settings = package["contributes"]["configuration"]["properties"]
    assert settings["spdl.server.path"]["default"] == "spdl" and settings["spdl.server.args"]["default"] == ["lsp"]
    source = (VSCODE / "extension.js").read_text(encoding="utf-8")
    assert "vscode-languageclient/node" in source and "server.path" in source
    config = load("language-configuration.json")
    assert config["comments"] == {"lineComment": "//", "blockComment": ["/*", "*/"]}
    assert ["{", "}"] in config["brackets"] and any(p["open"] == "{" for p in config["autoClosingPairs"])
    assert (VSCODE / "README.md").is_file()
