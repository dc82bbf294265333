from pathlib import Path

import pytest

import spdl
from spdl.backends.cpsat import Options, solve
from spdl.scheduling.verify import verify
from spdl.semantics.snapshot import Snapshot, apply_snapshot

ROOT = Path(__file__).resolve().parents[2]
FAST = Options(time_limit=5, workers=2, improve_seconds=0.2)


@pytest.fixture
def model():
    return spdl.load(ROOT / "examples" / "block_and_post.spd")


def test_done_and_in_progress_jobs(model):
    snap = Snapshot.model_validate({"time": 10, "done": ["move_block"],
                                    "in_progress": [{"job": "move_post", "robots": ["gripper"], "until": 30}]})
    rest = apply_snapshot(model, snap)
    schedule = solve(rest, FAST)
    assert [j.job for j in schedule.jobs] == ["weld_post"]
    assert schedule.jobs[0].start == 30 and verify(rest, schedule) == []


def test_down_robot_is_never_used():
    model = spdl.loads("""
    operation grasp;
    robot a { at = (0, 0); speed = 1 m/s; can grasp = 1 s; }
    robot b { at = (5, 0); speed = 1 m/s; can grasp = 3 s; }
    job j1 { at = (0, 0); plan { grasp } }
    job j2 { at = (1, 0); plan { grasp } }
    """)
    assert {r for j in solve(model, FAST).jobs for r in j.robots.values()} == {"a"}
    rest = apply_snapshot(model, Snapshot.model_validate({"robots": {"a": {"down": True}}}))
    schedule = solve(rest, FAST)
    assert {r for j in schedule.jobs for r in j.robots.values()} == {"b"} and verify(rest, schedule) == []


def test_a_job_nobody_left_can_staff_is_reported(model):
    rest = apply_snapshot(model, Snapshot.model_validate({"robots": {"gripper": {"down": True}}}))
    with pytest.raises(spdl.SpdlError) as info:
        solve(rest, FAST)
    (d,) = info.value.diagnostics
    assert d.code == "E604" and "weld_post" in d.message and d.notes == ["robots down: gripper"]


def test_broken_component_redoes_its_move_and_what_follows(model):
    snap = Snapshot.model_validate({"time": 50, "done": ["move_block", "move_post", "weld_post"], "broken": ["post"]})
    rest = apply_snapshot(model, snap)
    assert rest.state.jobs_done == ["move_block"]
    schedule = solve(rest, FAST)
    assert {j.job for j in schedule.jobs} == {"move_post", "weld_post"} and min(j.start for j in schedule.jobs) >= 50
    assert verify(rest, schedule) == []


def test_robot_location_from_snapshot(model):
    rest = apply_snapshot(model, Snapshot.model_validate({"robots": {"gripper": {"at": "build"}}}))
    assert rest.state.robots["gripper"].location.point == "build"


def test_bad_snapshots_are_refused(model):
    for bad in ({"done": ["nope"]}, {"robots": {"ghost": {"down": True}}}, {"broken": ["gear"]},
                {"robots": {"gripper": {"at": "moon"}}}):
        with pytest.raises(spdl.SpdlError) as info:
            apply_snapshot(model, Snapshot.model_validate(bad))
        assert info.value.diagnostics[0].code == "E701"
