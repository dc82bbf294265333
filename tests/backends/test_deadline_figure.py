"""E601 says by how much a deadline is missed: the earliest end the bound allows, or CP-SAT's earliest end."""

from __future__ import annotations

from pathlib import Path

import pytest

import spdl
from spdl.cpsat import Options, solve

ROOT = Path(__file__).resolve().parents[2]
FAST = Options(time_limit=5)


def _e601(model) -> spdl.Diagnostic:
    with pytest.raises(spdl.SpdlError) as info:
        solve(model, FAST)
    (d,) = info.value.diagnostics
    assert d.code == "E601"
    return d


def test_a_deadline_the_chain_already_misses_gets_the_bound():
    model = spdl.load(ROOT / "examples" / "bad" / "W008_deadline_out_of_reach.spd")
    d = _e601(model)
    assert d.notes[0] == "`weld_post` cannot end before 19 s; the deadline is 15 s"
    assert d.notes[1].startswith("the bound: the precedence chain `move_block` -> `weld_post`")


def test_a_deadline_missed_for_a_shared_robot_gets_cpsats_earliest_end():
    # the chain alone ends at 19 s, but one gripper carries both parts: it walks back 10 s for the post,
    # and holds it for the weld, so the weld ends at 43 s at the earliest
    text = (ROOT / "examples" / "bad" / "W008_deadline_out_of_reach.spd").read_text(encoding="utf-8")
    model = spdl.loads(text.replace("deadline = 15 s;", "deadline = 20 s;"))
    assert not [d for d in spdl.check(text.replace("deadline = 15 s;", "deadline = 20 s;")) if d.code == "W008"]
    d = _e601(model)
    assert d.notes[0] == "the earliest `weld_post` can end, every other rule kept, is 43 s; the deadline is 20 s"


def test_two_deadlines_met_alone_but_not_together():
    model = spdl.loads("""
model { unit time = s; }
operation work;
robot r { can work = 4 s; }
job a { plan { work } deadline = 5 s; }
job b { plan { work } deadline = 5 s; }
""")
    with pytest.raises(spdl.SpdlError) as info:
        solve(model, FAST)
    first = info.value.diagnostics[0]
    assert first.code == "E601"
    assert first.notes[0].endswith("the deadline is 5 s: alone it is met, not together with the other deadlines")
    assert "every other rule but the deadlines in conflict kept, is 4 s" in first.notes[0]
