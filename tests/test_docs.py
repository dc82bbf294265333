"""The documentation's code runs as written.

Every fenced block in README.md and docs/ that claims to run is run or checked here:

* a ``python`` block runs, as a script from the repository's root, in a fresh interpreter (a block marked
  ``python fragment`` is an outline of calls, not a script, and is only compiled);
* every ``spdl ...`` line of a ``sh`` block parses with the command line's own parser, so a flag the CLI does
  not have (or no longer has) fails here, and the example files it names exist;
* a ``spd`` block under a ``### CODE`` heading of docs/diagnostics.md gives that code (the solving commands'
  codes, E6xx-E8xx, are run through the commands by tests/cli/test_diagnostics_doc.py);
* every other ``spd`` block parses without a syntax error (blocks of the language guide may be fragments whose
  names are declared elsewhere, but never text the parser refuses).

A block that needs an optional extra says so after the language (``python ray``) and is skipped without it.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from extras import require_extra

import spdl
from spdl.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.S | re.M)
HEADING = re.compile(r"^### ([EW]\d{3})\s*$", re.M)
SYNTAX_CODES = {"E001", "E002", "E003", "E004", "E005"}


@dataclass(frozen=True)
class Block:
    path: Path
    line: int
    language: str
    tags: tuple[str, ...]
    text: str
    section_code: str | None

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks() -> list[Block]:
    found = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        headings = [(m.start(), m.group(1)) for m in HEADING.finditer(text)] if path.name == "diagnostics.md" else []
        for match in FENCE.finditer(text):
            language, *tags = match.group(1).split() or [""]
            code = next((c for start, c in reversed(headings) if start < match.start()), None)
            found.append(Block(path, text.count("\n", 0, match.start()) + 1, language, tuple(tags), match.group(2),
                               code))
    return found


BLOCKS = blocks()


def of(language: str) -> list[Block]:
    return [b for b in BLOCKS if b.language == language]


def _ids(items: list[Block]) -> list[str]:
    return [b.id for b in items]


@pytest.mark.parametrize("block", of("python"), ids=_ids(of("python")))
def test_python_blocks_run(block: Block, tmp_path: Path):
    compile(block.text, block.id, "exec")
    if "fragment" in block.tags:
        return
    for extra in ("ray",):
        if extra in block.tags:
            require_extra(extra)
    done = subprocess.run([sys.executable, "-c", block.text], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert done.returncode == 0, f"{block.id} failed:\n{done.stderr[-3000:]}"


def spdl_lines(block: Block) -> list[list[str]]:
    """The ``spdl`` invocations of a shell block: each line's commands, after ``&&``, comments and ``cd`` dropped."""
    commands = []
    for raw in block.text.replace("\\\n", " ").splitlines():
        line = raw.split(" #")[0].strip()
        for part in re.split(r"&&|\|\||;", line):
            words = shlex.split(part.split("<")[0].split(">")[0], comments=True) if part.strip() else []
            if words and words[0] == "spdl":
                commands.append(words[1:])
    return commands


SHELL = [b for b in of("sh") if spdl_lines(b)]


@pytest.mark.parametrize("block", SHELL, ids=_ids(SHELL))
def test_shell_blocks_use_real_flags(block: Block):
    parser = build_parser()
    cwd = ROOT / "examples" if "cd examples" in block.text else ROOT
    for argv in spdl_lines(block):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                parser.parse_args(argv)
            except SystemExit as exit:
                assert exit.code == 0, f"{block.id}: `spdl {shlex.join(argv)}` does not parse: {err.getvalue()}"
        for word in argv:
            if word.startswith(("examples/", "bench/data/")) and "*" not in word:
                assert (cwd / word).exists(), f"{block.id}: `spdl {shlex.join(argv)}` names {word}, which is missing"


#: codes a command reports after the front end (solving, snapshots, schedules): their examples are run through the
#: commands by tests/cli/test_diagnostics_doc.py; here they are only parsed
COMMAND_CODES = ("E6", "E7", "E8")
DIAGNOSTIC_EXAMPLES = [b for b in of("spd") if b.section_code and not b.section_code.startswith(COMMAND_CODES)]
OTHER_SPD = [b for b in of("spd") if b not in DIAGNOSTIC_EXAMPLES]


@pytest.mark.parametrize("block", DIAGNOSTIC_EXAMPLES, ids=_ids(DIAGNOSTIC_EXAMPLES))
def test_diagnostic_examples_give_their_code(block: Block):
    # includes in the examples name the helper files beside the examples of examples/bad/
    found = {d.code for d in spdl.check(block.text, filename=str(ROOT / "examples" / "bad" / "example.spd"))}
    assert block.section_code in found, f"{block.id}: the example of {block.section_code} gives {sorted(found)}"


@pytest.mark.parametrize("block", OTHER_SPD, ids=_ids(OTHER_SPD))
def test_spd_blocks_parse(block: Block):
    syntax = [d for d in spdl.check(block.text, filename="example.spd") if d.code in SYNTAX_CODES]
    assert not syntax, f"{block.id}: {[str(d) for d in syntax]}"


def test_the_collection_finds_the_blocks():
    # a change of the fence pattern that silently matches nothing would pass every test above
    assert len(of("python")) >= 5 and len(SHELL) >= 8 and len(DIAGNOSTIC_EXAMPLES) >= 39 and len(OTHER_SPD) >= 20


def readme_commands() -> list[str]:
    """The two commands of the README's "Two commands" section: install, then test."""
    section = (ROOT / "README.md").read_text(encoding="utf-8").split("## Two commands", 1)[1].split("\n## ", 1)[0]
    return [m.group(2).strip() for m in FENCE.finditer(section) if m.group(1).strip() == "sh"]


def test_ci_runs_the_readme_commands_verbatim_first_each_in_a_fresh_shell():
    install, test = readme_commands()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    heredocs = re.findall(r"^bash --noprofile --norc -euo pipefail <<'(\w+)'\n(.*?)\n\1$", ci, re.S | re.M)
    assert [body for _, body in heredocs[:2]] == [install, test]
    # nothing runs before them but the shell's own set-up
    before = ci.split("bash --noprofile", 1)[0]
    assert [line for line in before.splitlines() if line and not line.startswith("#")] == \
        ["set -euo pipefail", 'cd "$(dirname "$0")/.."']
    # the test command needs no activated environment: it names the venv's interpreter
    assert test.startswith(".venv/bin/python -m pytest") and "-m \"not slow\"" in test
    assert ".venv" in install and "pip install -e '.[dev]'" in install
