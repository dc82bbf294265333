"""The independent checker: each rule broken on purpose is reported with its jobs, robots and times."""

from pathlib import Path

import pytest

import spdl
from spdl.scheduling.dispatch import dispatch
from spdl.scheduling.schedule import Schedule
from spdl.scheduling.verify import verify

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def model():
    return spdl.load(ROOT / "examples" / "block_and_post.spd")


@pytest.fixture
def good(model) -> Schedule:
    schedule = dispatch(model, "ect")
    assert verify(model, schedule) == []
    return schedule


def edited(schedule: Schedule, job: str, **changes) -> Schedule:
    copy = schedule.model_copy(deep=True)
    entry = copy.by_job()[job]
    for key, value in changes.items():
        setattr(entry, key, value)
    return copy


def rules(model, schedule) -> set[str]:
    return {v.rule for v in verify(model, schedule)}


def test_precedence_violation(model, good):
    s = edited(good, "weld_post", start=20.0, end=25.0)
    violations = [v for v in verify(model, s) if v.rule == "precedence"]
    assert violations and violations[0].jobs == ["move_post", "weld_post"] and violations[0].times == [38.0, 20.0]


def test_wrong_duration_and_makespan(model, good):
    s = edited(good, "weld_post", end=50.0)
    assert {"duration", "makespan"} <= rules(model, s)


def test_robot_overlap_and_travel(model, good):
    assert "overlap" in rules(model, edited(good, "move_post", start=10.0, end=24.0))
    assert "travel" in rules(model, edited(good, "move_post", start=15.0, end=29.0))


def test_abilities_and_unknown_things(model, good):
    assert "unknown-robot" in rules(model, edited(good, "move_block", robots={"grasp": "nobody"}))
    assert "operations" in rules(model, edited(good, "move_block", robots={"weld": "welder"}))
    assert "unknown-plan" in rules(model, edited(good, "move_block", plan="other"))
    assert "missing-job" in rules(model, good.model_copy(update={"jobs": good.jobs[1:]}))


def test_continuity_violation(model, good):
    s = edited(good, "weld_post", robots={"grasp": "welder", "weld": "gripper"})
    assert "continuity" in rules(model, s)


def test_distinct_robots(model, good):
    s = edited(good, "weld_post", robots={"grasp": "welder", "weld": "welder"})
    assert "distinct-robots" in rules(model, s)


def test_deadline_and_down_robot():
    model = spdl.loads("operation w;\nrobot r { can w = 5 s; }\njob j { plan { w } deadline = 3 s; }\n"
                       "state { r.down = true; }\n")
    s = Schedule(status="feasible", makespan=5, jobs=[{"job": "j", "plan": "p1", "start": 0, "end": 5, "robots": {"w": "r"}}])
    assert {"deadline", "robot-down"} <= rules(model, s)


def test_energy_budget():
    model = spdl.loads("operation w;\nrobot r { energy = 10 J; can w = 1 s, energy(6 J); }\n"
                       "job a { plan { w } }\njob b { plan { w } }\n")
    s = Schedule(status="feasible", makespan=2, jobs=[
        {"job": "a", "plan": "p1", "start": 0, "end": 1, "robots": {"w": "r"}},
        {"job": "b", "plan": "p1", "start": 1, "end": 2, "robots": {"w": "r"}}])
    (v,) = verify(model, s)
    assert v.rule == "energy" and v.robots == ["r"]


def test_a_schedule_of_another_model_is_said_to_be_foreign_first():
    model = spdl.load(ROOT / "examples" / "block_and_post.spd")
    other = spdl.loads("operation w;\nrobot r { can w = 1 s; }\njob a { plan { w } }\njob b { plan { w } }\n")
    violations = verify(model, dispatch(other, "ect"))
    assert violations[0].rule == "foreign-schedule" and "does not belong" in violations[0].message
    assert len(violations) > 1
    assert all(v.rule != "foreign-schedule" for v in verify(model, dispatch(model, "ect")))
