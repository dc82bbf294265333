"""The schedule's solve facts, and the snapshot's time under its own name (old files still read)."""

import json

import pytest

from spdl.diagnostics import SpdlError
from spdl.scheduling.schedule import Schedule


def test_old_files_with_time_still_read(tmp_path):
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"status": "feasible", "objective": 10, "lower_bound": 8, "time": 3.0}))
    schedule = Schedule.read(path)
    assert schedule.snapshot_time == 3.0 and schedule.time == 3.0 and schedule.gap == pytest.approx(0.2)
    written = json.loads(schedule.model_dump_json())
    assert written["snapshot_time"] == 3.0 and "time" not in written
    assert schedule.model_copy(update={"time": 5.0}).snapshot_time == 5.0


def test_solve_facts_are_strict(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"status": "optimal", "solve_seconds": -1, "gap": NaN, "stages": {"makespan": "x"}}')
    with pytest.raises(SpdlError) as failure:
        Schedule.read(path)
    text = str(failure.value.diagnostics[0].notes)
    assert "solve_seconds" in text and "gap" in text and "stages" in text
