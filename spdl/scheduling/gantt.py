"""Gantt charts of schedules: one row per robot, a bar per job it works on.

:func:`plot_gantt` draws a :class:`~spdl.scheduling.schedule.Schedule` of a model with
matplotlib (the optional extra ``plot``; imported only when a chart is drawn,
with the Agg backend, so no display is needed):

* a bar per (job, robot) from the job's start to its end, labelled with the job
  name, abbreviated (or left out) when the bar is too narrow for it;
* the travel before each job as a thin hatched bar ending where the job starts,
  the same travel the checker (:mod:`spdl.scheduling.verify`) allows for: from the robot's
  initial location (``state``, else its ``at``), then from where each job ends;
* colours per job type (``type``), else per kind (move, affix, task);
* precedence as thin light-grey arrows from the end of a predecessor's bar to
  the start of its successor's, drawn behind the bars;
* the makespan as a dashed line, the title giving makespan and status, the
  x axis in the model's time unit.

The file format follows the suffix of ``path``: ``.png`` or ``.svg``.
"""

from __future__ import annotations

import re
from pathlib import Path

from spdl import ir
from spdl.scheduling.schedule import Schedule, ScheduledJob
from spdl.semantics.instance import Instance

__all__ = ["plot_gantt", "plot_map"]

FORMATS = {".png": "png", ".svg": "svg"}
MISSING = "the Gantt chart needs matplotlib: pip install 'spdl[plot]'"

BAR = 0.62
TRAVEL = 0.18
FONT = 7.0


def _category(job: ir.Job | None) -> str:
    if job is None:
        return "unknown job"
    return job.type or job.kind


def _natural(text: str) -> list:
    return [(0, int(part), "") if part.isdigit() else (1, 0, part) for part in re.split(r"(\d+)", text) if part]


def _abbreviations(name: str):
    """``name``, then ever shorter forms of it: without underscores, then cut with an ellipsis."""
    yield name
    compact = name.replace("_", "")
    if compact != name:
        yield compact
    for n in range(len(compact) - 1, 1, -1):
        yield compact[:n] + "…"


def _travel_bars(model: ir.Model, schedule: Schedule, rows: dict[str, list[ScheduledJob]]) -> list[tuple[str, float, float]]:
    """``(robot, from, to)`` for each travel before a job (times in model units), from the semantic core."""
    try:
        instance = Instance(model, schedule.duration, tick=schedule.tick)
    except (ValueError, KeyError):  # an unknown duration statistic: travel does not depend on it
        instance = Instance(model, "mean", tick=schedule.tick)
    jobs = {j.name: j for j in model.jobs}
    locations = instance.locations
    bars = []
    for robot, items in rows.items():
        if robot not in instance.robot_index:
            continue
        start = instance.robots[instance.robot_index[robot]]
        where = start.location
        for e in sorted(items, key=lambda e: (e.start, e.end)):
            job = jobs.get(e.job)
            if job is None:
                continue
            try:
                ticks = instance.travel(start.index, where, locations.id(job.start))
            except ValueError:  # speed 0: cannot travel; nothing sensible to draw
                ticks = 0
            if ticks:
                travel = instance.time(ticks)
                bars.append((robot, e.start - travel, e.start))
            if job.end is not None:
                where = locations.id(job.end)
    return bars


def plot_gantt(model: ir.Model, schedule: Schedule, path: str | Path, *, title: str | None = None) -> Path:
    """Draw ``schedule`` of ``model`` as a Gantt chart into ``path`` (``.png`` or ``.svg``); return the path."""
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(f"cannot write a Gantt chart as `{path.suffix or path.name}`: use a .png or .svg file")
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.colors import to_rgb
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch
    except ImportError:
        raise RuntimeError(MISSING) from None

    jobs = {j.name: j for j in model.jobs}

    # rows: the model's robots in order, then any robot only the schedule names
    names = [r.name for r in model.robots]
    rows: dict[str, list[ScheduledJob]] = {name: [] for name in names}
    for e in schedule.jobs:
        for robot in dict.fromkeys(e.robots.values()):
            rows.setdefault(robot, []).append(e)
    y = {robot: i for i, robot in enumerate(rows)}
    travel = _travel_bars(model, schedule, rows)

    ends = [e.end for e in schedule.jobs]
    makespan = schedule.makespan if schedule.makespan is not None else max(ends, default=0.0)
    low = min([schedule.time, 0.0] + [start for _, start, _ in travel] + [e.start for e in schedule.jobs])
    high = max([makespan] + ends) or 1.0
    span = high - low or 1.0

    width = min(24.0, 8.0 + 0.08 * len(schedule.jobs))
    height = 1.6 + 0.42 * max(1, len(rows))
    fig = Figure(figsize=(width, height), dpi=110)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_xlim(low - 0.01 * span, high + 0.03 * span)
    ax.set_ylim(len(rows) - 0.5, -0.5)  # first robot on top
    fig.tight_layout()

    # colours per category, in natural order (job2 before job10)
    palette = [c["color"] for c in matplotlib.rcParams["axes.prop_cycle"]]
    found = sorted({_category(jobs.get(e.job)) for e in schedule.jobs}, key=_natural)
    categories = {category: palette[i % len(palette)] for i, category in enumerate(found)}

    # labels are measured: the longest form of the name that fits in its bar
    renderer = canvas.get_renderer()
    pixels_per_unit = ax.get_window_extent(renderer).width / (ax.get_xlim()[1] - ax.get_xlim()[0])
    padding = 0.5 * FONT * fig.dpi / 72.0

    for robot, start, end in travel:
        ax.barh(y[robot], end - start, left=start, height=TRAVEL, facecolor="white", edgecolor="0.45",
                hatch="////", linewidth=0.5, zorder=2)
    for robot, items in rows.items():
        for e in items:
            colour = categories[_category(jobs.get(e.job))]
            ax.barh(y[robot], e.end - e.start, left=e.start, height=BAR, color=colour, edgecolor="black",
                    linewidth=0.5, zorder=3)
            room = (e.end - e.start) * pixels_per_unit - padding
            if room < padding:
                continue
            text = ax.text((e.start + e.end) / 2, y[robot], e.job, ha="center", va="center", fontsize=FONT,
                           color=_ink(to_rgb(colour)), zorder=4, clip_on=True)
            for label in _abbreviations(e.job):
                text.set_text(label)
                if text.get_window_extent(renderer).width <= room:
                    break
            else:
                text.remove()

    # precedence: between the closest rows of the two jobs, behind the bars
    placed = {e.job: e for e in schedule.jobs}
    arcs = 0
    for arc in model.precedence:
        a, b = placed.get(arc.source), placed.get(arc.target)
        if a is None or b is None or not a.robots or not b.robots:
            continue
        ra, rb = min(((p, q) for p in set(a.robots.values()) for q in set(b.robots.values())),
                     key=lambda pq: (abs(y[pq[0]] - y[pq[1]]), y[pq[0]], y[pq[1]]))
        if ra == rb and b.start - a.end <= 1e-9 * span:
            continue  # back to back on one row: the order is plain
        ax.annotate("", xy=(b.start, y[rb]), xytext=(a.end, y[ra]), zorder=1,
                    arrowprops={"arrowstyle": "-|>", "color": "0.72", "linewidth": 0.6, "shrinkA": 0, "shrinkB": 0,
                                "mutation_scale": 6})
        arcs += 1

    ax.axvline(makespan, color="0.3", linestyle="--", linewidth=0.8, zorder=1)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels(list(rows))
    unit = model.units.time
    ax.set_xlabel(f"time ({unit})")
    ax.grid(axis="x", color="0.92", linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    ax.set_title(title or _title(model, schedule, makespan), fontsize=10)

    handles: list[Patch | Line2D] = [Patch(facecolor=colour, edgecolor="black", linewidth=0.5, label=category)
                                     for category, colour in categories.items()]
    if travel:
        handles.append(Patch(facecolor="white", edgecolor="0.45", hatch="////", linewidth=0.5, label="travel"))
    if arcs:
        handles.append(Line2D([], [], color="0.72", linewidth=0.8, label="precedence"))
    handles.append(Line2D([], [], color="0.3", linestyle="--", linewidth=0.8, label="makespan"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)

    fig.savefig(path, format=fmt, bbox_inches="tight")
    return path


def _title(model: ir.Model, schedule: Schedule, makespan: float) -> str:
    parts = [f"makespan {makespan:g} {model.units.time}", schedule.status]
    if schedule.method:
        parts.append(schedule.method)
    if schedule.lower_bound is not None and schedule.status != "optimal":
        parts.append(f"lower bound {schedule.lower_bound:g}")
    return f"{model.name or 'schedule'}: " + ", ".join(parts)


def _ink(rgb: tuple[float, float, float]) -> str:
    """Black or white text, whichever reads better on a colour."""
    r, g, b = rgb
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"


def plot_map(model: ir.Model, schedule: Schedule, path: str | Path, *, title: str | None = None) -> Path:
    """Draw each robot's route on the plane into ``path`` (``.png`` or ``.svg``): the model's points, the
    jobs where they are done, and per robot (one colour each) arrows from its start through its jobs in
    the order it does them (a job that ends elsewhere, a move, adds the leg to its goal). Only the first
    two coordinates are drawn; a model with no places raises ``ValueError``."""
    from spdl.semantics.instance import Instance

    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(f"cannot write a map as `{path.suffix or path.name}`: use a .png or .svg file")
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
    except ImportError:
        raise RuntimeError(MISSING.replace("Gantt chart", "map")) from None
    instance = Instance(model, schedule.duration, tick=schedule.tick)
    table = instance.locations.table

    def xy(loc_id: int) -> tuple[float, float] | None:
        loc = table[loc_id]
        if loc is None or not loc.coords:
            return None
        coords = [*loc.coords, 0.0]
        return float(coords[0]), float(coords[1])

    specs = {s.name: s for s in instance.jobs}
    placed = [p for p in (xy(s.start) for s in instance.jobs) if p is not None]
    if not placed:
        raise ValueError("the model's jobs have no places: there is no map to draw")
    fig = Figure(figsize=(7.5, 6.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for point in model.points:
        if len(point.location) >= 2:
            px, py = point.location[0], point.location[1]
            ax.plot(px, py, marker="s", color="0.6", markersize=5, zorder=2)
            ax.annotate(point.name, (px, py), fontsize=FONT, color="0.4", xytext=(3, 3), textcoords="offset points")
    ax.scatter([p[0] for p in placed], [p[1] for p in placed], s=14, color="0.75", zorder=2, linewidths=0)
    cmap = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
            "tab:cyan", "tab:gray"]
    handles = []
    by_robot: dict[str, list[ScheduledJob]] = {}
    for e in schedule.jobs:
        for robot in dict.fromkeys(e.robots.values()):
            by_robot.setdefault(robot, []).append(e)
    for i, robot in enumerate(r.name for r in instance.robot_objs):
        colour = cmap[i % len(cmap)]
        start = instance.robots[instance.robot_index[robot]]
        where = xy(start.location)
        if where is not None:
            ax.plot(*where, marker="o", color=colour, markersize=8, markeredgecolor="black", zorder=4)
        for e in sorted(by_robot.get(robot, []), key=lambda e: (e.start, e.end)):
            spec = specs.get(e.job)
            if spec is None:
                continue
            for target in (xy(spec.start), xy(spec.end)):
                if target is None:
                    continue
                if where is not None and target != where:
                    ax.annotate("", xy=target, xytext=where, zorder=3,
                                arrowprops={"arrowstyle": "-|>", "color": colour, "linewidth": 1.0,
                                            "shrinkA": 2, "shrinkB": 2, "mutation_scale": 8})
                where = target
            here = xy(spec.start)
            if here is not None:
                ax.plot(*here, marker=".", color=colour, markersize=6, zorder=4)
        handles.append(Line2D([], [], color=colour, marker="o", linewidth=1.0, label=f"{robot} ({len(by_robot.get(robot, []))} jobs)"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({model.units.distance})")
    ax.set_ylabel(f"y ({model.units.distance})")
    ax.grid(color="0.93", linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    makespan = schedule.makespan if schedule.makespan is not None else max((e.end for e in schedule.jobs), default=0.0)
    ax.set_title(title or _title(model, schedule, makespan), fontsize=10)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.savefig(path, format=fmt, bbox_inches="tight")
    return path
