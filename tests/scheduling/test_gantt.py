"""Gantt charts of schedules (the optional matplotlib extra)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import spdl
from spdl.lang.importers import import_file
from spdl.scheduling.dispatch import dispatch
from spdl.scheduling.gantt import _travel_bars, gantt_figure, map_figure, plot_gantt, short_ids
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


def test_short_ids_and_their_key():
    ids, key = short_ids(["move_chord_in[3]", "move_chord_out[3]", "fix_out[5]", "inspect_tip", "j10_o3", "job[27]"])
    assert ids == {"move_chord_in[3]": "mci3", "move_chord_out[3]": "mco3", "fix_out[5]": "fo5", "inspect_tip": "it",
                   "j10_o3": "j10o3", "job[27]": "j27"}
    # one entry per family the id does not spell out (j10_o3 is only its name without the underscore)
    assert key == [("fo", "fix_out[…]"), ("it", "inspect_tip"), ("j", "job[…]"), ("mci", "move_chord_in[…]"),
                   ("mco", "move_chord_out[…]")]


def test_short_ids_take_more_letters_then_numbers_when_initials_collide():
    ids, key = short_ids(["move_in[1]", "make_it[1]"])
    assert ids == {"make_it[1]": "mait1", "move_in[1]": "moin1"} and len(key) == 2
    ids, key = short_ids(["a1", "a[1]"])  # no shorter form tells them apart: numbered, each in the key
    assert sorted(ids.values()) == ["1", "2"] and sorted(key) == [("1", "a1"), ("2", "a[1]")]


# ---------------------------------------------------------------------- layout, measured from the drawn text
def _drawn_texts(fig) -> list:
    """Every text the figure draws: non-empty, visible, tick labels only for ticks inside the view."""
    from matplotlib.text import Text

    ticks = set()
    shown = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            low, high = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks():
                ticks.add(id(tick.label1))
                ticks.add(id(tick.label2))
                if tick.label1.get_visible() and low - 1e-9 <= tick.get_loc() <= high + 1e-9:
                    shown.append(tick.label1)
    for text in fig.findobj(Text):
        if id(text) in ticks or not text.get_visible() or not text.get_text().strip():
            continue
        shown.append(text)
    return shown


def _assert_readable(fig) -> list:
    renderer = fig.canvas.get_renderer()
    texts = _drawn_texts(fig)
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
    page = fig.bbox
    for label, box in boxes:
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, \
            f"`{label}` at {box} is outside the figure {page}"
    for i, (a, box_a) in enumerate(boxes):
        for b, box_b in boxes[i + 1:]:
            assert not box_a.overlaps(box_b), f"`{a}` overlaps `{b}`: {box_a} and {box_b}"
    return texts


def _assert_bar_labels_inside_their_bars(fig) -> int:
    from matplotlib.patches import Rectangle

    renderer = fig.canvas.get_renderer()
    (ax,) = [a for a in fig.axes if a.patches]
    bars = [p.get_window_extent(renderer) for p in ax.patches if isinstance(p, Rectangle)]
    inside = [t for t in ax.texts if t.get_gid() == "bar-label"]
    for text in inside:
        box = text.get_window_extent(renderer)
        assert any(b.x0 <= box.x0 and box.x1 <= b.x1 and b.y0 <= box.y0 and box.y1 <= b.y1 for b in bars), \
            f"`{text.get_text()}` is not inside its bar"
    return len(inside)


@pytest.fixture(scope="module")
def truss():
    model = spdl.load(ROOT / "examples" / "truss.spd")
    return model, dispatch(model, "ect")


@pytest.fixture(scope="module")
def fifty_jobs():
    """A project of the paper's scenario: 50 jobs with three robots travelling between them."""
    from spdl.semantics.scenario import sample_project

    model = sample_project(spdl.load(ROOT / "examples" / "paper_rl.spd"))
    assert len(model.jobs) == 50
    return model, dispatch(model, "ect")


@pytest.mark.parametrize("case", ["truss", "fifty_jobs"])
def test_the_gantt_chart_reads_at_a_glance(matplotlib, case, request):
    model, schedule = request.getfixturevalue(case)
    fig = gantt_figure(model, schedule)
    texts = _assert_readable(fig)
    inside = _assert_bar_labels_inside_their_bars(fig)
    labelled = {t.get_text() for t in texts if t.get_gid() in ("bar-label", "above-label")}
    ids, key = short_ids([e.job for e in schedule.jobs])
    # nearly every job is told apart on the chart, by its name or its id, and the key explains the ids
    named = {name for name in ids if name in labelled or ids[name] in labelled}
    assert len(named) >= 0.9 * len(ids), sorted(set(ids) - named)
    assert inside >= 0.3 * len(schedule.jobs)
    legend = {t.get_text() for t in texts}
    assert {f"{short} = {meaning}" for short, meaning in key} <= legend
    assert not any(t.get_text().endswith("…") for t in texts if t.get_gid())  # no name cut to "mo…"
    # no precedence arrows unless asked: annotations with no text are arrows
    assert not [t for t in fig.axes[0].texts if not t.get_text()]


def test_precedence_arrows_on_request(matplotlib, truss):
    model, schedule = truss
    fig = gantt_figure(model, schedule, precedence=True)
    arrows = [t for t in fig.axes[0].texts if not t.get_text()]
    assert arrows
    assert "precedence" in {t.get_text() for t in _drawn_texts(fig)}


@pytest.mark.parametrize("case", ["truss", "fifty_jobs"])
def test_the_map_reads_at_a_glance(matplotlib, case, request):
    model, schedule = request.getfixturevalue(case)
    fig = map_figure(model, schedule)
    texts = _assert_readable(fig)
    renderer = fig.canvas.get_renderer()
    (ax,) = [a for a in fig.axes if a.get_xlabel()]
    points = [t for t in texts if t.get_gid() == "point-label"]
    assert len(points) == len([p for p in model.points if len(p.location) >= 2])
    frame = ax.get_window_extent(renderer)
    for text in points:  # inside the axes, and on no point's marker
        box = text.get_window_extent(renderer)
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1, text.get_text()
        for p in model.points:
            x, y = ax.transData.transform(p.location[:2])
            assert not box.contains(x, y), (text.get_text(), p.name)
    # every arrow ends inside the axes (annotations do not widen the limits by themselves)
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    for arrow in [t for t in ax.texts if not t.get_text()]:
        for x, y in (arrow.xy, arrow.xyann):
            assert x0 <= x <= x1 and y0 <= y <= y1
    assert "projection" not in ax.get_title()


def test_the_map_says_when_it_drops_a_third_coordinate(matplotlib):
    model = spdl.loads("""
model deep { unit time = s; unit distance = m; }
operation grasp;
point dock { at = (0, 0, 0); }
point top { at = (4, 3, 6); }
robot a { at = dock; speed = 1 m/s; can grasp = 2 s; }
job lift { plan { grasp } at = top; }
""")
    fig = map_figure(model, dispatch(model, "ect"))
    _assert_readable(fig)
    assert "x–y projection of 3-D coordinates" in fig.axes[0].get_title()
