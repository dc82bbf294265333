"""Golden diagnostics: one small bad model per diagnostic code.

Each ``examples/bad/<CODE>_<what>.spd`` must produce ``<CODE>``; the full list of
diagnostics (positions, notes, help) is compared with ``tests/lang/golden/<name>.json``.
Files ending in ``_helper.spd`` are included by another case and are not cases
themselves. Regenerate the goldens with ``SPDL_UPDATE_GOLDEN=1 pytest tests/lang/test_golden.py``
and review the diff by eye.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import spdl
from spdl.diagnostics import CODES, INPUT_CODES

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "examples" / "bad"
GOLDEN = ROOT / "tests" / "lang" / "golden"
UPDATE = os.environ.get("SPDL_UPDATE_GOLDEN") == "1"

CASES = sorted(p for p in BAD.glob("*.spd") if not p.stem.endswith("_helper"))


def _code(path: Path) -> str:
    return path.stem.split("_", 1)[0]


@pytest.fixture(autouse=True)
def _repo_root(monkeypatch):
    """Paths in diagnostics are as given: run from the repo root with relative paths."""
    monkeypatch.chdir(ROOT)


def _diagnostics(path: Path) -> list[dict]:
    relative = path.relative_to(ROOT)
    out = []
    for d in spdl.check(Path(relative.as_posix())):
        entry = d.to_dict()
        if entry["file"] is not None:
            entry["file"] = Path(entry["file"]).as_posix()
        out.append(entry)
    return out


def test_there_are_cases():
    assert CASES, "no examples/bad/*.spd found"


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_golden(path: Path):
    got = _diagnostics(path)
    golden = GOLDEN / f"{path.stem}.json"
    if UPDATE:
        GOLDEN.mkdir(parents=True, exist_ok=True)
        golden.write_text(json.dumps(got, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    assert golden.is_file(), f"no golden for {path.name}; run with SPDL_UPDATE_GOLDEN=1"
    assert got == json.loads(golden.read_text(encoding="utf-8"))


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_case_produces_its_code(path: Path):
    code = _code(path)
    assert code in CODES, f"{path.name} is named after an unknown code {code}"
    got = _diagnostics(path)
    assert code in {d["code"] for d in got}, f"{path.name} does not produce {code}: {got}"
    for d in got:
        assert d["line"] is not None and d["column"] is not None, d
        assert d["file"].startswith("examples/bad/"), d
        assert (d["end_line"], d["end_column"]) > (d["line"], d["column"]), d


def test_every_code_has_a_case():
    covered = {_code(p) for p in CASES}
    missing = sorted(set(CODES) - covered - INPUT_CODES)  # E505 (a missing input) is tested in tests/cli
    assert not missing, f"codes without an examples/bad case: {missing}"


def test_every_golden_has_a_case():
    stale = sorted(p.name for p in GOLDEN.glob("*.json") if not (BAD / f"{p.stem}.spd").is_file())
    assert not stale, f"goldens without a case: {stale}"


def test_helpers_are_included_by_a_case():
    helpers = [p for p in BAD.glob("*_helper.spd")]
    texts = "\n".join(p.read_text(encoding="utf-8") for p in CASES)
    for helper in helpers:
        assert f'"{helper.name}"' in texts, f"{helper.name} is not included by any case"


def test_messages_are_worded():
    """No grammar terminal names (SEMICOLON, __ANON_0, $END) leak into messages."""
    import re

    for path in CASES:
        for d in _diagnostics(path):
            text = " ".join([d["message"], d["help"] or "", *d["notes"]])
            assert not re.search(r"\b[A-Z_]{4,}\b|\$END|__ANON", text), (path.name, text)
