"""The examples of docs/diagnostics.md that have no file in examples/bad (E505 and the solving commands' codes)
are run as written: each ```text block of `$ ` commands, in a folder holding the `NAME.spd` blocks of its section
and the snapshots the text names, prints exactly what the block shows."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "diagnostics.md"
#: the files the examples read that the page shows only by content
FILES = {"robot_down.json": '{"robots": {"r": {"down": true}}}\n', "snap.json": '{"done": ["nope"]}\n',
         "far.json": '{"robots": {"r": {"at": [1e20, 0]}}}\n'}


def _sections() -> dict[str, str]:
    text = DOC.read_text(encoding="utf-8")
    parts = re.split(r"^### (\w+)\n", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def _cases() -> list[tuple[str, str]]:
    sections = _sections()
    wanted = [c for c in sections if c == "E505" or c[:2] in ("E6", "E7", "E8")]
    return [(code, block) for code in wanted for block in re.findall(r"```text\n(\$ .*?)```", sections[code], re.S)]


CASES = _cases()


def test_the_solving_codes_have_examples():
    assert {code for code, _ in CASES} >= {"E505", "E601", "E602", "E603", "E604", "E606", "E701", "E702", "E801"}


@pytest.mark.parametrize("code, block", CASES, ids=[f"{c}-{i}" for i, (c, _) in enumerate(CASES)])
def test_the_example_prints_what_the_page_shows(tmp_path, code, block):
    models = "".join(text for c, text in _sections().items() if c == "E505" or c[:2] in ("E6", "E7", "E8"))
    for name, body in re.findall(r"^`([\w.]+\.spd)`[^\n]*:\n\n```spd\n(.*?)```", models, re.S | re.M):
        (tmp_path / name).write_text(body, encoding="utf-8")
    for name, body in FILES.items():
        (tmp_path / name).write_text(body, encoding="utf-8")
    (tmp_path / "latin1.spd").write_bytes(b"operation a;\n\xff\n")  # not UTF-8 on line 2
    cwd = tmp_path
    if code == "E505" and "examples/" in block:  # run from the repository root, as the page says
        cwd = ROOT
    expected, got = [], []
    for line in block.splitlines(keepends=True):
        if line.startswith("$ "):
            command = line[2:].strip()
            env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
                   "COLUMNS": "200", "NO_COLOR": "1"}
            proc = subprocess.run(["bash", "-c", command + " 2>&1"], cwd=cwd, env=env, capture_output=True, text=True,
                                  timeout=120, stdin=subprocess.DEVNULL)
            got.append(proc.stdout)
        else:
            expected.append(line)
    assert "".join(got) == "".join(expected)
