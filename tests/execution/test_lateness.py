"""Lateness under execution: per due date, deadline and windows, the probability of ending late and the
lateness's distribution across episodes, in the API, the table and the JSON."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

import spdl
from spdl.execution import lateness
from spdl.execution.execute import ExecuteOptions, execute
from spdl.scheduling.verify import tardiness
from spdl.semantics.instance import Instance

FAST = ExecuteOptions(plan_time=0.5, replan_time=0.2, keep_schedule=True)

#: one robot, two jobs due at 3 s: whatever the order, the second is late (by 2 s or by 4 s)
CROWDED = """
model crowded { unit time = s; }
operation w;
robot r { can w = 3 s; }
job first { plan { w } due = 3 s; }
job second { plan { w } due = 3 s; deadline = 100 s; }
"""

#: half the time the job takes 6 s, 2 s after its due date and past its window's close
COIN = """
model coin { unit time = s; }
operation w;
robot r { can w = {2: 0.5, 6: 0.5} s; }
job j { plan { w } due = 4 s; window = [(0 s, 4 s), (10 s, 20 s)]; }
"""


def test_a_bound_measures_how_late_a_run_ends():
    due = lateness.Bound("j", "due", 10)
    assert (due.late_by(0, 9), due.late_by(0, 10), due.late_by(4, 13)) == (0, 0, 3)
    windows = lateness.Bound("j", "window", windows=((0, 10), (20, 30)))
    assert windows.late_by(2, 12) == 2  # past the first window's close
    assert windows.late_by(21, 29) == 0 and windows.late_by(22, 35) == 5  # started in the second


def test_the_bounds_of_an_instance_in_ticks():
    model = spdl.loads(COIN.replace("model coin { unit time = s; }", "model coin { unit time = s; tick = 0.5 s; }"))
    (due, window) = lateness.bounds_of(Instance(model).jobs)
    assert (due.kind, due.tick) == ("due", 8)
    assert (window.kind, window.windows) == ("window", ((0, 8), (20, 40)))
    assert due.to_dict(0.5) == {"job": "j", "bound": "due", "at": 4.0}
    assert lateness.has_bounds(model) and not lateness.has_bounds(spdl.loads(CROWDED.replace(" due = 3 s;", "")
                                                                             .replace(" deadline = 100 s;", "")))


def test_summaries():
    assert lateness.summarize([0, 0, 2, 4], 0.5) == {"episodes": 4, "p_late": 0.5, "mean": 0.75, "p50": 0.5,
                                                     "p95": pytest.approx(1.85), "max": 2.0}
    assert lateness.summarize([], 1.0)["p_late"] is None


def test_a_deterministic_execution_is_as_late_as_its_schedule():
    model = spdl.loads(CROWDED)
    (result,) = execute(model, ["replay"], 3, 0, options=FAST)
    entries = {(x["job"], x["bound"]): x for x in result.lateness()}
    assert set(entries) == {("first", "due"), ("second", "due"), ("second", "deadline")}
    measured = tardiness(model, result.episodes[0].schedule)
    for lateness_of in measured.jobs:
        x = entries[(lateness_of.job, "due")]
        assert x["mean"] == x["max"] == x["p50"] == lateness_of.tardiness
        assert x["p_late"] == (1.0 if lateness_of.late else 0.0)
    assert sum(entries[(j, "due")]["mean"] for j in ("first", "second")) == measured.total == 3.0
    assert entries[("second", "deadline")]["p_late"] == 0.0


def test_the_probability_of_being_late():
    n = 400
    (result,) = execute(spdl.loads(COIN), ["ect"], n, 7, options=FAST)
    due, window = result.lateness()
    assert (due["bound"], window["bound"]) == ("due", "window")
    assert abs(due["p_late"] - 0.5) < 3.3 * math.sqrt(0.25 / n)  # a fair coin, 99.9 %
    assert due["max"] == 2.0 and due["mean"] == pytest.approx(2.0 * due["p_late"])
    # it starts at 0 in its first window, which closes at its due date: late against both alike
    assert window["windows"] == [[0.0, 4.0], [10.0, 20.0]]
    assert {k: window[k] for k in ("p_late", "mean", "p50", "p95", "max")} == \
        {k: due[k] for k in ("p_late", "mean", "p50", "p95", "max")}


def test_the_command_reports_lateness_in_the_table_and_the_json(tmp_path):
    path = tmp_path / "coin.spd"
    path.write_text(COIN)
    run = [sys.executable, "-m", "spdl", "execute", str(path), "-p", "replay,ect", "-n", "20", "--plan-time", "0.5"]
    text = subprocess.run(run, capture_output=True, text=True, check=False)
    assert text.returncode == 0, text.stderr
    assert "lateness [s]" in text.stdout and "P(late)" in text.stdout and "window" in text.stdout
    done = subprocess.run(run + ["--format", "json"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    for policy in data["policies"]:
        assert [(x["job"], x["bound"]) for x in policy["lateness"]] == [("j", "due"), ("j", "window")]
        assert {"p_late", "mean", "p50", "p95", "max", "episodes"} <= set(policy["lateness"][0])


# ------------------------------------------------------------------ the project's deadline
def test_the_project_deadline_risk_is_the_share_of_episodes_past_it():
    """COIN ends at 2 s or 6 s, a fair coin: against a deadline of 4 s about half miss, each by 2 s."""
    n = 400
    options = ExecuteOptions(plan_time=0.5, replan_time=0.2, deadline=4.0)
    (result,) = execute(spdl.loads(COIN), ["ect"], n, 7, options=options)
    risk = result.summary()["deadline"]
    misses = sum(m > 4.0 for m in result.makespans)
    assert risk["missed"] == misses and risk["episodes"] == n and risk["incomplete"] == 0
    assert risk["p_miss"] == misses / n and abs(risk["p_miss"] - 0.5) < 3.3 * math.sqrt(0.25 / n)
    low, high = risk["p_miss_ci"]
    assert low < risk["p_miss"] < high and high - low < 0.11
    assert risk["max"] == 2.0 and risk["mean"] == pytest.approx(2.0 * risk["p_miss"])
    # at the longer end and beyond: never missed, and the interval still says it is a sample
    (result,) = execute(spdl.loads(COIN), ["ect"], 50, 7, options=ExecuteOptions(plan_time=0.5, deadline=6.0))
    risk = result.summary()["deadline"]
    assert risk["missed"] == 0 and risk["p_miss"] == 0.0 and risk["max"] == 0.0
    assert risk["p_miss_ci"][0] == 0.0 and 0.05 < risk["p_miss_ci"][1] < 0.1


def test_no_deadline_no_risk_and_a_bad_one_is_refused():
    (result,) = execute(spdl.loads(COIN), ["ect"], 5, 7, options=FAST)
    assert "deadline" not in result.summary()
    with pytest.raises(ValueError, match="deadline"):
        execute(spdl.loads(COIN), ["ect"], 5, 7, options=ExecuteOptions(deadline=-1.0))


def test_the_command_reports_the_deadline_in_its_units(tmp_path):
    """`--deadline 0.1 min` is 6 s in a model of seconds: the table, the JSON and bad input as one line."""
    path = tmp_path / "coin.spd"
    path.write_text(COIN)
    run = [sys.executable, "-m", "spdl", "execute", str(path), "-p", "ect", "-n", "30"]
    text = subprocess.run(run + ["--deadline", "4"], capture_output=True, text=True, check=False)
    assert text.returncode == 0, text.stderr
    assert "the project's deadline 4 s" in text.stdout and "P(miss)" in text.stdout
    done = subprocess.run(run + ["--deadline", "0.1 min", "--format", "json"], capture_output=True, text=True,
                          check=False)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["deadline"] == pytest.approx(6.0)
    (policy,) = data["policies"]
    assert policy["deadline"]["missed"] == 0 and policy["deadline"]["at"] == pytest.approx(6.0)
    for bad, said in (("4 m", "not a unit of time"), ("soon", "a time such as"), ("4 fortnights", "unknown unit")):
        failed = subprocess.run(run + ["--deadline", bad], capture_output=True, text=True, check=False)
        assert failed.returncode != 0 and said in failed.stderr and "Traceback" not in failed.stderr


def test_the_share_interval_is_wilson_s():
    from spdl.execution.stats import share_interval

    low, high = share_interval(5, 40)  # the textbook case: 5 of 40
    assert low == pytest.approx(0.05460, abs=1e-4) and high == pytest.approx(0.26112, abs=1e-4)
    assert share_interval(0, 40) == [0.0, pytest.approx(1.959963984540054**2 / (40 + 1.959963984540054**2))]
    assert share_interval(40, 40)[1] == 1.0 and share_interval(0, 0) is None
