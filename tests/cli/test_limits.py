"""Bad values on the command line and in the documents it reads are refused with the range allowed (exit 2
for a flag, 1 for a document), never an internal error: seeds, counts, sweep ranges, snapshot and schedule
numbers, Ray without a cluster or without the [ray] extra (issue 20)."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import pytest

from spdl.cli import main
from spdl.cli.common import MAX_EPISODES, MAX_SEED

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "internal error" not in err and "Traceback" not in err, err
    return code, out, err


# ------------------------------------------------------------------ seeds
SEEDED = [("solve", "--method", "random"), ("solve",), ("simulate", "-n", "1"), ("execute", "-n", "1", "-p", "ect"),
          ("sweep", "-D", "x=1")]


@pytest.mark.parametrize("command", SEEDED, ids=lambda c: " ".join(c))
@pytest.mark.parametrize("seed", ["-1", str(MAX_SEED + 1), "1" + "0" * 5000, "x"])
def test_every_seed_is_one_range(capsys, command, seed):
    code, out, err = run(capsys, command[0], EXAMPLE, *command[1:], "--seed", seed)
    assert code == 2 and out == ""
    assert "argument --seed: the seed" in err and "0 to 2,147,483,647" in err
    assert len(err) < 2000  # a 5,000-digit seed is not echoed back


@pytest.mark.parametrize("seed", ["0", str(MAX_SEED)])
def test_the_ends_of_the_seed_range_run(capsys, seed):
    code, out, _ = run(capsys, "solve", EXAMPLE, "--method", "random", "--seed", seed)
    assert code == 0 and "schedule of block_and_post" in out


# ------------------------------------------------------------------ counts
@pytest.mark.parametrize("argv", [
    ("simulate", EXAMPLE, "-n", "1000000000000"),
    ("execute", EXAMPLE, "-n", "1000000000000", "-p", "ect"),
    ("sweep", EXAMPLE, "-D", "x=1", "--execute", "ect", "-n", "1000000000000"),
    ("simulate", EXAMPLE, "-n", "9" * 5000),
])
def test_too_many_episodes_are_refused_at_once(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert f"at most {MAX_EPISODES:,} episodes" in err and "another --seed" in err


@pytest.mark.parametrize("command", ["execute", "simulate"])
def test_episodes_count_over_every_policy(capsys, command):
    code, _, err = run(capsys, command, EXAMPLE, "-n", str(MAX_EPISODES // 2 + 1), "-p", "ect,greedy")
    assert code == 2 and "under 2 policies are 1,000,002 episodes, more than the 1,000,000" in err


@pytest.mark.parametrize("command", ["execute", "simulate", "sweep"])
def test_too_many_workers_are_refused(capsys, command):
    extra = ("-D", "x=1") if command == "sweep" else ()
    code, _, err = run(capsys, command, EXAMPLE, *extra, "-j", "100000")
    assert code == 2 and "at most 256 worker processes" in err and "--ray" in err


@pytest.mark.parametrize("vary, words", [
    ("n=1..1000000000", "has 1,000,000,000 values, more than the 10,000 design points"),
    ("n=1.." + "9" * 400, "has too many values"),
    ("n=0..1:0.0000000001", "has 10,000,000,001 values"),
])
def test_huge_sweep_ranges_are_refused(capsys, vary, words):
    code, out, err = run(capsys, "sweep", EXAMPLE, "-D", vary)
    assert code == 2 and out == "" and words in err and len(err) < 1000


def test_too_many_design_points_are_refused(capsys):
    code, _, err = run(capsys, "sweep", EXAMPLE, "-D", "a=1..200", "-D", "b=1..200")
    assert code == 2 and "40,000 design points, more than the 10,000" in err


@pytest.mark.parametrize("argv, flag", [
    (("execute", EXAMPLE, "-p", "replay", "--plan-time", "1e300"), "--plan-time"),
    (("execute", EXAMPLE, "-p", "replan", "--replan-time", "86401"), "--replan-time"),
    (("sweep", EXAMPLE, "-D", "x=1", "--execute", "replay", "--time-limit", "1e300"), "--time-limit"),
])
def test_planning_budgets_are_at_most_a_day(capsys, argv, flag):
    """The initial plan runs 400 routes steps per second of budget: 1e300 s would never end."""
    code, _, err = run(capsys, *argv)
    assert code == 2 and f"argument {flag}: a planning budget is at most 86,400 s (a day)" in err


# ------------------------------------------------------------------ documents
@pytest.mark.parametrize("snapshot, where", [
    ('{"time": 1e16}', "time: 1e16 is too large"),
    ('{"robots": {"gripper": {"at": [1e20, 0]}}}', "robots.gripper.at[0]: 1e20 is too large"),
    ('{"in_progress": [{"job": "move_block", "robots": ["gripper"], "until": 1e300}]}', "in_progress[0].until: 1e300"),
    ('{"time": ' + "1" * 5000 + "}", "time: 111111"),
])
@pytest.mark.parametrize("command", [("solve", "--method", "ect"), ("solve", "--method", "cpsat", "--time-limit", "1"),
                                     ("solve", "--method", "greedy"), ("mdp",)], ids=lambda c: " ".join(c))
def test_huge_snapshot_numbers_are_refused_at_their_path(capsys, tmp_path, snapshot, where, command):
    state = tmp_path / "s.json"
    state.write_text(snapshot)
    code, out, err = run(capsys, command[0], EXAMPLE, *command[1:], "--state", state)
    assert code == 1
    assert "error[E701]" in err and where in err and "from -2^53 to 2^53" in err


def test_a_huge_number_in_a_schedule_is_refused_by_verify(capsys, tmp_path):
    schedule = tmp_path / "s.json"
    code, _, _ = run(capsys, "solve", EXAMPLE, "--method", "ect", "-o", schedule)
    assert code == 0
    text = json.loads(schedule.read_text())
    text["jobs"][0]["start"] = "@"
    schedule.write_text(json.dumps(text).replace('"@"', "9" * 5000))
    code, _, err = run(capsys, "verify", EXAMPLE, schedule)
    assert code == 1 and "error[E702]" in err and "jobs[0].start: 9999" in err and "too large" in err


def test_a_late_snapshot_time_for_a_fine_tick_names_the_range(capsys, tmp_path):
    model = tmp_path / "m.spd"
    model.write_text(EXAMPLE.read_text().replace("objective = makespan;", "objective = makespan;\n    tick = 0.001 s;"))
    state = tmp_path / "s.json"
    state.write_text('{"time": 1e13}')
    code, _, err = run(capsys, "solve", model, "--method", "ect", "--state", state)
    assert code == 1 and "error[E701]" in err and "at time" in err and "from 0 to 1.09951e+09 s" in err


# ------------------------------------------------------------------ Ray
RAY_COMMANDS = [("execute", "-n", "2", "-p", "ect"), ("simulate", "-n", "2", "-p", "ect"), ("sweep", "-D", "x=1")]


@pytest.mark.parametrize("command", RAY_COMMANDS, ids=lambda c: c[0])
def test_ray_missing_names_the_extra(capsys, monkeypatch, command):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    code, out, err = run(capsys, command[0], EXAMPLE, *command[1:], "--ray", "auto")
    assert code == 1 and out == ""
    assert "Ray is not installed" in err and "[ray]" in err and "pip install 'spdl[ray]'" in err


def _ray_without_a_cluster() -> types.ModuleType:
    """A stand-in for ray whose init behaves as the real one does with no cluster running."""
    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: False  # type: ignore[attr-defined]

    def init(address=None, **kwargs):
        raise ConnectionError("Could not find any running Ray instance. Please specify the one to connect to by "
                              "setting `--address` flag or `RAY_ADDRESS` environment variable.")

    fake.init = init  # type: ignore[attr-defined]
    return fake


@pytest.mark.parametrize("command", RAY_COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("address, where", [("auto", "on this machine or in RAY_ADDRESS"),
                                            ("ray://head:10001", "at ray://head:10001")])
def test_ray_without_a_cluster_says_how_to_start_one(capsys, monkeypatch, command, address, where):
    monkeypatch.setitem(sys.modules, "ray", _ray_without_a_cluster())
    code, out, err = run(capsys, command[0], EXAMPLE, *command[1:], "--ray", address)
    assert code == 1 and out == ""
    assert f"no running Ray cluster found {where}" in err
    assert "`ray start --head`" in err and "--ray local" in err and "Could not find any running Ray instance" in err
