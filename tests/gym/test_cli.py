from __future__ import annotations

import json

import pytest

from spdl import backends
from spdl.cli import main

from .conftest import EXAMPLES

PAPER = str(EXAMPLES / "paper_rl.spd")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_gym_is_a_registered_target():
    assert "gym" in backends.available()
    env = backends.get("gym").compile(__import__("spdl").load(PAPER), {"query": "event", "observation": "flat"})
    assert env.query == "event" and env.observation_space.shape == (3 * 10 + 3 * 7 + 9 + 2,)


def test_compile_gym_prints_the_spaces(capsys, tmp_path):
    code, out, err = run(capsys, "compile", PAPER, "--target", "gym")
    assert code == 0, err
    assert "Discrete(10): 3 slots x 3 options + wait (action 9)" in out
    assert "robots      (3, 10) in [0, 1]" in out
    path = tmp_path / "spaces.json"
    code, out, err = run(capsys, "compile", PAPER, "--target", "gym", "-O", "distances=false", "-o", str(path))
    data = json.loads(path.read_text())
    assert code == 0 and data["action_space"] == "Discrete(10)" and "distances" not in data["observation"]


def test_compile_gym_errors(capsys):
    assert run(capsys, "compile", PAPER, "--target", "gym", "-O", "query=bad")[0] == 2
    assert run(capsys, "compile", PAPER, "--target", "gym", "-O", "nope=1")[0] == 2
    assert run(capsys, "compile", PAPER, "--target", "gym", "-O", "distances=maybe")[0] == 2
    code, _, err = run(capsys, "compile", str(EXAMPLES / "include" / "truss_common.spd"), "--target", "gym")
    assert code == 1 and "nothing to schedule" in err


def test_simulate_greedy_beats_random(capsys):
    code, out, err = run(capsys, "simulate", PAPER, "--policy", "random,greedy", "--episodes", "15", "--format", "json")
    assert code == 0, err
    data = json.loads(out)
    means = {p["policy"]: p["mean"] for p in data["policies"]}
    assert means["greedy"] < means["random"]
    assert data["time_unit"] == "step" and len(data["policies"][0]["makespans"]) == 15


def test_simulate_table(capsys):
    code, out, err = run(capsys, "simulate", PAPER, "-p", "greedy", "-p", "ect", "-n", "3", "--query", "step")
    assert code == 0, err
    header = out.splitlines()[1].split()
    assert header == ["policy", "commit", "episodes", "mean", "std", "min", "p5", "p50", "p95", "max"]
    assert out.splitlines()[0].startswith("makespan [step] over 3 episodes of paper_rl")
    assert [line.split()[:2] for line in out.splitlines()[3:5]] == [["greedy", "idle"], ["ect", "idle"]]


def test_simulate_cpsat_replay(capsys):
    code, out, err = run(capsys, "simulate", str(EXAMPLES / "block_and_post.spd"), "-p", "cpsat", "-n", "2",
                         "--durations", "mean", "--time-limit", "2", "--format", "json")
    assert code == 0, err
    (stats,) = json.loads(out)["policies"]
    assert stats["makespans"] == [43.0, 43.0] and stats["commit"] == "early"


@pytest.mark.parametrize("argv", [["-p", "nope"], ["--durations", "median"], ["-n", "0"], ["--commit", "later"],
                                  ["-p", "mdp", "--commit", "early"], ["-p", "replay"]])
def test_simulate_usage_errors(capsys, argv):
    assert run(capsys, "simulate", PAPER, *argv)[0] == 2
