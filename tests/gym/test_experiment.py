"""examples/rl: the test projects' generator, the baselines, and committed results re-evaluated exactly."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from extras import require_extra

from .conftest import EXAMPLES

RL = EXAMPLES / "rl"
sys.path.insert(0, str(RL))

import projects  # noqa: E402


def test_splitmix64_reference_values():
    draw = projects.splitmix64(0)
    # SplitMix64's published first outputs for seed 0
    assert [next(draw) for _ in range(3)] == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]


def test_generator_reproduces_the_committed_projects():
    data = json.loads((RL / "test_projects.json").read_text())
    assert len(data) == 100
    for s in range(100):
        assert [list(j) for j in projects.project_jobs(s)] == data[str(s)]
    assert data["0"][0] == ["alignment", 0, 19]


def test_parse_range():
    assert projects.parse_range("0..3,7") == [0, 1, 2, 3, 7]
    assert projects.parse_range("5") == [5]


def test_test_project_runs_in_the_env():
    import spdl
    from spdl.gym import AssemblyEnv, ECTPolicy
    from spdl.gym.simulate import run_episode
    from spdl.scheduling.dispatch import dispatch

    model = spdl.load(EXAMPLES / "paper_rl.spd")
    project = projects.make_project(model, 0)
    assert [j.name for j in project.jobs][:2] == ["job[0]", "job[1]"] and len(project.jobs) == 50
    assert tuple(project.jobs[0].start.coords) == (0.0, 19.0) and project.jobs[0].type == "Alignment"
    env = AssemblyEnv(model, query="event")
    episode = run_episode(env, ECTPolicy(), seed=0, options={"project": project})
    # the env's ECT with the 3-job window is the dispatcher's ECT with window=3 (one definition)
    assert episode.makespan == dispatch(project, "ect", window=3).makespan
    flat = projects.make_project(model, 0, travel=False)
    assert all(r.speed is None for r in flat.robots)


def test_learned_rule_with_zero_weights_is_ect():
    from rule_search import FEATURES, LearnedRule

    import spdl
    from spdl.gym import AssemblyEnv, ECTPolicy
    from spdl.gym.simulate import run_episode

    model = spdl.load(EXAMPLES / "paper_rl.spd")
    env = AssemblyEnv(model, query="event")
    for s in (1, 2):
        options = {"project": projects.make_project(model, s)}
        a = run_episode(env, LearnedRule(np.zeros(len(FEATURES))), seed=0, options=options, keep_schedule=True)
        b = run_episode(env, ECTPolicy(), seed=0, options=options, keep_schedule=True)
        assert a.makespan == b.makespan and a.schedule.jobs == b.schedule.jobs


def test_window_cpsat_finishes_and_is_valid():
    from baselines import WindowCPSAT

    import spdl
    from spdl.gym import AssemblyEnv
    from spdl.gym.simulate import run_episode

    model = spdl.load(EXAMPLES / "paper_rl.spd")
    project = projects.make_project(model, 3)
    project.jobs = project.jobs[:8]
    env = AssemblyEnv(model, query="event")
    policy = WindowCPSAT(time_limit=0.5)
    episode = run_episode(env, policy, seed=0, options={"project": project})
    assert episode.makespan is not None and policy.solves > 0


COMMITTED = sorted((RL / "results" / "runs").glob("*.json"))
#: the finished deciding runs (train.py deciding), one per configuration
DECIDING = [p for p in sorted((RL / "results" / "deciding").glob("*.json")) if not p.name.endswith(".ckpt.json")]


@pytest.mark.parametrize("path", [p for p in COMMITTED if "rule" in p.name][:1] +
                         [p for p in COMMITTED if p.name.startswith("maskppo-dist-event")][:1] +
                         [p for p in COMMITTED if p.name.startswith("ppo-dist-step-expanded")][:1] +
                         [p for p in COMMITTED if p.name.startswith("maskppo-dist-event-makespan-bc-s")][:1] +
                         list({p.name.rsplit("-s", 1)[0]: p for p in DECIDING}.values()),
                         ids=lambda p: p.stem)
@pytest.mark.extra
def test_evaluate_reproduces_a_committed_row(path, capsys):
    if not path.name.startswith("rule"):
        require_extra("sb3_contrib")
    import train

    meta = json.loads(path.read_text())
    few = meta["test_projects"][:3]
    makespans = train.evaluate(path.with_suffix(".zip") if meta["spec"]["algo"] != "rule" else path, few)
    assert makespans == meta["test_makespans"][:3]
    assert "matches the stored results" in capsys.readouterr().out
