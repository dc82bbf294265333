"""The one walk over a robot's jobs (Schedule.robot_walk): start order, ties by end then name, the
operation keys kept; and the checker, the costs, the charts and CP-SAT's hint all follow it."""

from __future__ import annotations

from pathlib import Path

from spdl.scheduling.schedule import Schedule, ScheduledJob, operation_of, robot_walk

SPDL = Path(__file__).resolve().parents[2] / "spdl"


def _entry(job: str, start: float, end: float, **robots: str) -> ScheduledJob:
    return ScheduledJob(job=job, plan="p", start=start, end=end, robots=robots)


def test_each_robot_in_start_order_ties_by_end_then_name():
    b = _entry("b", 4, 6, weld="r0")
    a = _entry("a", 0, 2, weld="r0", hold="r1")
    z = _entry("z", 4, 4, weld="r0")
    y = _entry("y", 4, 4, weld="r0")
    walk = robot_walk([b, a, z, y])
    assert list(walk) == ["r0", "r1"]  # in order of first appearance
    assert [(e.job, k) for e, k in walk["r0"]] == [("a", "weld"), ("y", "weld"), ("z", "weld"), ("b", "weld")]
    assert [(e.job, k) for e, k in walk["r1"]] == [("a", "hold")]


def test_robot_jobs_counts_a_job_once_and_operation_of_inverts_the_keys():
    twice = _entry("a", 0, 2, hold="r0", **{"hold#2": "r0"})
    schedule = Schedule(status="feasible", jobs=[_entry("b", 3, 5, weld="r0"), twice])
    assert [k for _, k in schedule.robot_walk()["r0"]] == ["hold", "hold#2", "weld"]
    assert [e.job for e in schedule.robot_jobs()["r0"]] == ["a", "b"]
    assert operation_of("hold#2") == "hold" and operation_of("weld") == "weld"


def test_the_walk_is_written_once():
    for module in ("scheduling/verify.py", "scheduling/gantt.py", "execution/sweep.py", "cpsat/objective.py",
                   "cpsat/variables.py"):
        text = (SPDL / module).read_text(encoding="utf-8")
        assert "robot_walk" in text or "robot_jobs" in text, module
        assert "(e.start, e.end)" not in text and "per_robot" not in text, module
