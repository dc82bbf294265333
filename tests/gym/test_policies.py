from __future__ import annotations

import numpy as np
import pytest

import spdl
from spdl.gym import AssemblyEnv, ECTPolicy, GreedyPolicy, RandomPolicy, ReplayPolicy
from spdl.gym.simulate import replay, run_episode, simulate
from spdl.scheduling.verify import verify
from spdl.semantics.scenario import sample_project

from .conftest import EXAMPLES

PAPER = EXAMPLES / "paper_rl.spd"


@pytest.fixture(scope="module")
def block_schedule():
    from spdl import cpsat

    model = spdl.load(EXAMPLES / "block_and_post.spd")
    return model, cpsat.solve(model, cpsat.Options(time_limit=5))


@pytest.mark.parametrize("query", ["step", "event"])
def test_replaying_cpsat_on_block_and_post_gives_43(block_schedule, query):
    model, schedule = block_schedule
    assert schedule.makespan == 43
    env = AssemblyEnv(model, durations="mean", query=query)
    policy = ReplayPolicy(schedule)
    episode = run_episode(env, policy, seed=0, keep_schedule=True)
    assert episode.makespan == 43 and policy.deviations == 0
    assert verify(model, episode.schedule) == []
    assert {j.job: j.robots for j in episode.schedule.jobs} == {j.job: j.robots for j in schedule.jobs}


def test_replay_left_justifies_a_schedule_with_slack(block_schedule):
    model, schedule = block_schedule
    late = schedule.model_copy(deep=True)
    for job in late.jobs:  # everything 10 s later: still valid, makespan 53
        job.start += 10
        job.end += 10
    late.makespan = late.objective = 53
    assert verify(model, late) == []
    trajectory = replay(model, late)
    assert trajectory.makespan == 43 and verify(model, trajectory) == []


def test_replay_on_a_sampled_paper_project_is_exact():
    from spdl import cpsat

    project = sample_project(spdl.load(PAPER), seed=0)
    schedule = cpsat.solve(project, cpsat.Options(time_limit=3))
    trajectory = replay(project, schedule)
    assert trajectory.makespan <= schedule.makespan
    assert verify(project, trajectory) == []


@pytest.mark.parametrize("policy", [RandomPolicy(seed=1), GreedyPolicy(), ECTPolicy(),
                                    RandomPolicy(seed=2, include_wait=True)], ids=lambda p: p.name)
@pytest.mark.parametrize("name", ["block_and_post.spd", "truss.spd"])
def test_policies_give_valid_trajectories(policy, name):
    model = spdl.load(EXAMPLES / name)
    env = AssemblyEnv(model, durations="mean", query="event")
    episode = run_episode(env, policy, seed=0, keep_schedule=True)
    assert episode.makespan is not None
    assert verify(model, episode.schedule) == []


def test_policies_only_take_valid_actions():
    env = AssemblyEnv(PAPER, query="step")
    for policy in (RandomPolicy(seed=0), GreedyPolicy(), ECTPolicy()):
        env.reset(seed=3)
        while True:
            action = policy(env)
            assert env.action_masks()[action]
            _, _, terminated, truncated, info = env.step(action)
            assert not info["invalid_action"]
            if terminated or truncated:
                break


def test_greedy_and_ect_beat_random_on_the_paper_scenario():
    model = spdl.load(PAPER)
    stats = {s.policy: np.mean(s.makespans) for s in simulate(model, ["random", "greedy", "ect"], 10, seed=0)}
    assert stats["ect"] < stats["greedy"] < stats["random"]


def test_greedy_takes_the_fastest_idle_robot():
    model = spdl.loads("""
    operation work;
    robot near { at = (0, 0); speed = 1 m/s; can work = 5 s; }
    robot quick { at = (50, 0); speed = 1 m/s; can work = 1 s; }
    job j { at = (0, 0); plan { work } }
    """)
    for policy, robot in ((GreedyPolicy(), "quick"), (ECTPolicy(), "near")):
        episode = run_episode(AssemblyEnv(model, query="event"), policy, keep_schedule=True)
        assert episode.schedule.jobs[0].robots == {"work": robot}


def test_cpsat_policy_in_simulate():
    model = spdl.load(EXAMPLES / "block_and_post.spd")
    (stats,) = simulate(model, ["cpsat"], 3, seed=0, durations="mean", time_limit=2)
    assert stats.makespans == [43.0] * 3 and stats.solves == 1
