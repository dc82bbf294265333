"""Gantt charts of schedules (the optional matplotlib extra)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import spdl
from spdl.lang.importers import import_file
from spdl.scheduling.gantt import _abbreviations, _travel_bars, plot_gantt
from spdl.scheduling.schedule import Schedule, ScheduledJob

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def matplotlib():
    return pytest.importorskip("matplotlib")


@pytest.fixture
def block_and_post():
    model = spdl.load(ROOT / "examples" / "block_and_post.spd")
    # gripper: carries the block (grasp 4 + 10 m at 1 m/s), walks back 10 s, carries the post,
    # then holds while the welder welds at the build point (weld 5 s)
    schedule = Schedule(status="feasible", makespan=43, method="by hand", jobs=[
        ScheduledJob(job="move_block", plan="p1", start=0, end=14, robots={"grasp": "gripper"}),
        ScheduledJob(job="move_post", plan="p1", start=24, end=38, robots={"grasp": "gripper"}),
        ScheduledJob(job="weld_post", plan="p1", start=38, end=43, robots={"grasp": "gripper", "weld": "welder"}),
    ])
    return model, schedule


def test_png_and_svg(matplotlib, block_and_post, tmp_path):
    model, schedule = block_and_post
    png = plot_gantt(model, schedule, tmp_path / "chart.png")
    svg = plot_gantt(model, schedule, tmp_path / "chart.svg")
    assert png == tmp_path / "chart.png" and svg == tmp_path / "chart.svg"
    assert png.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert svg.stat().st_size > 1000 and "<svg" in svg.read_text()
    assert "matplotlib" in sys.modules


def test_travel_follows_the_robots(block_and_post):
    model, schedule = block_and_post
    rows = {"gripper": list(schedule.jobs), "welder": [schedule.jobs[2]]}
    # the gripper ends move_block at the build point and walks 10 m back to the storage for the post;
    # move_post ends at the build point, where the weld is: no travel; the welder starts there
    assert _travel_bars(model, schedule, rows) == [("gripper", 14.0, 24.0)]


def test_benchmark_chart(matplotlib, tmp_path):
    model = spdl.loads(import_file(ROOT / "bench" / "data" / "la01.txt"))
    # a feasible, if slow, schedule: every operation after the previous one
    jobs, t = [], 0.0
    for job in model.jobs:
        op = job.plans[0].operations[0].operation
        (robot,) = [r for r in model.robots if r.ability(op)]
        d = robot.ability(op).duration.value
        jobs.append(ScheduledJob(job=job.name, plan=job.plans[0].name, start=t, end=t + d, robots={op: robot.name}))
        t += d
    schedule = Schedule(status="heuristic", makespan=t, jobs=jobs, method="serial")
    out = plot_gantt(model, schedule, tmp_path / "la01.svg", title="la01, one operation at a time")
    assert out.stat().st_size > 10_000


def test_unknown_format(block_and_post, tmp_path):
    model, schedule = block_and_post
    with pytest.raises(ValueError, match=r"\.pdf"):
        plot_gantt(model, schedule, tmp_path / "chart.pdf")


def test_without_matplotlib(block_and_post, tmp_path, monkeypatch):
    model, schedule = block_and_post
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` now fails
    with pytest.raises(RuntimeError, match=r"pip install 'spdl\[plot\]'"):
        plot_gantt(model, schedule, tmp_path / "chart.png")
    assert not (tmp_path / "chart.png").exists()


def test_abbreviations():
    forms = list(_abbreviations("j10_o3"))
    assert forms[:3] == ["j10_o3", "j10o3", "j10o…"]
    assert forms[-1] == "j1…"
    assert list(_abbreviations("ab")) == ["ab"]
