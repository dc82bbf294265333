from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import spdl
import spdl.gym
from spdl.gym import AssemblyEnv, GreedyPolicy, RandomPolicy
from spdl.scheduling.verify import verify
from spdl.semantics.scenario import sample_project
from spdl.semantics.timing import Timing

from .conftest import EXAMPLES, examples_with_jobs, run

PAPER = EXAMPLES / "paper_rl.spd"


def test_examples_with_jobs_are_found():
    names = {p.name for p in examples_with_jobs()}
    assert {"paper_rl.spd", "block_and_post.spd", "truss.spd"} <= names
    assert "truss_common.spd" not in names  # no jobs, no scenario


@pytest.mark.parametrize("path", examples_with_jobs(), ids=lambda p: p.stem)
@pytest.mark.parametrize("query", ["step", "event"])
@pytest.mark.parametrize("observation", ["dict", "flat"])
def test_check_env(path, query, observation):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the env checker's warnings are failures too
        env = gymnasium.make("spdl/Assembly-v0", model=str(path), query=query, observation=observation)
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


def test_make_with_module_prefix_and_render():
    env = gymnasium.make("spdl.gym:spdl/Assembly-v0", model=str(PAPER), render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert "manipulator: idle" in text and "[0] job[0]" in text


def test_make_vec_async_runs():
    envs = gymnasium.make_vec("spdl/Assembly-v0", num_envs=2, vectorization_mode="async", model=str(PAPER),
                              query="event", observation="flat")
    try:
        obs, info = envs.reset(seed=1)
        assert obs.shape == (2,) + envs.single_observation_space.shape
        for _ in range(20):
            masks = np.stack(envs.call("action_masks"))
            actions = np.array([np.flatnonzero(m)[0] for m in masks])
            obs, rewards, terminated, truncated, info = envs.step(actions)
            assert envs.single_observation_space.contains(obs[0])
    finally:
        envs.close()


def test_same_seed_same_episode_different_seeds_differ():
    env = AssemblyEnv(PAPER, query="event")

    def episode(seed):
        rewards, infos = run(env, RandomPolicy(seed=7), seed=seed)
        return rewards, infos[-1]["schedule"]

    a, b, c = episode(3), episode(3), episode(4)
    assert a == b
    assert a[1] != c[1]


def test_stochastic_execution_is_seeded_and_varies():
    env = AssemblyEnv(EXAMPLES / "block_and_post.spd", query="event")
    assert not env.sim.deterministic
    spans = [run(env, GreedyPolicy(), seed=s)[1][-1]["makespan"] for s in range(8)]
    assert spans[:2] == [run(env, GreedyPolicy(), seed=s)[1][-1]["makespan"] for s in range(2)]
    assert len(set(spans)) > 1


def test_sampled_trajectories_break_only_durations():
    model = spdl.load(EXAMPLES / "block_and_post.spd")
    env = AssemblyEnv(model, query="step")
    for seed in range(5):
        _, infos = run(env, GreedyPolicy(), seed=seed)
        rules = {v.rule for v in verify(model, infos[-1]["schedule"])}
        assert rules <= {"duration"}


def test_deterministic_durations_equal_timing():
    model = spdl.load(EXAMPLES / "truss.spd")
    env = AssemblyEnv(model, durations="mean", query="event")
    assert env.sim.deterministic
    timing = Timing(model)
    for robot in model.robots:
        for ability in robot.abilities:
            i = env.sim.robot_index[robot.name]
            assert env.sim.fixed[(i, ability.operation)] == timing.duration(robot.name, ability.operation)
    _, infos = run(env, GreedyPolicy())
    assert verify(model, infos[-1]["schedule"]) == []


def test_cached_travel_is_timing_travel():
    model = spdl.load(EXAMPLES / "truss.spd")
    env = AssemblyEnv(model)
    sim, timing = env.sim, Timing(model)
    locations = [i for i, loc in enumerate(sim.locations) if loc is not None]
    for r, robot in enumerate(model.robots):
        for a in locations[:12]:
            for b in locations[:12]:
                assert sim.travel(r, a, b) == timing.travel(robot.name, sim.locations[a], sim.locations[b])


def test_scenario_jobs_are_those_of_sample_project():
    model = spdl.load(PAPER)
    env = AssemblyEnv(model)
    for seed in (0, 5, 123456):
        env.reset(options={"project_seed": seed})
        project = sample_project(model, seed=seed)
        assert [j.name for j in env.sim.jobs] == [j.name for j in project.jobs]
        assert [env.types[j.type] for j in env.sim.jobs] == [j.type for j in project.jobs]
        assert [tuple(env.sim.locations[j.start].coords) for j in env.sim.jobs] == [tuple(j.start.coords) for j in project.jobs]
        assert env.project == project


def test_reset_draws_a_new_project_each_time():
    env = AssemblyEnv(PAPER)
    env.reset(seed=0)
    first = [env.sim.jobs[j].start for j in range(10)]
    env.reset()
    assert [env.sim.jobs[j].start for j in range(10)] != first


def test_jobs_auto_and_explicit_project():
    env = AssemblyEnv(PAPER)
    assert env.jobs_source == "scenario" and env.visible == 3 and env.n_jobs == 50
    model = spdl.load(EXAMPLES / "block_and_post.spd")
    env = AssemblyEnv(model)
    assert env.jobs_source == "model" and env.visible == 3
    project = sample_project(spdl.load(PAPER), seed=9)
    env = AssemblyEnv(PAPER)
    env.reset(seed=0, options={"project": project})
    assert [j.name for j in env.sim.jobs] == [j.name for j in project.jobs]
    assert env.project is project


def test_visible_queue_and_t0():
    env = AssemblyEnv(PAPER, query="step")
    obs, info = env.reset(seed=2)
    assert env.sim.visible == [0, 1, 2]
    assert obs["queue"][:, 0].tolist() == [1, 1, 1]
    env.step(0)  # job[0] with its first option
    assert env.sim.visible == [1, 2, 3] and env.sim.t0[3] == 0
    env.step(env.wait_action)
    env.step(env.wait_action)
    assert env.sim.now == 2
    assert env.sim.t0[1] == 0


def test_precedence_gates_the_visible_queue():
    env = AssemblyEnv(EXAMPLES / "block_and_post.spd", durations="mean", query="step")
    env.reset(seed=0)
    assert [env.sim.jobs[j].name for j in env.sim.visible] == ["move_block"]
    mask = env.action_masks()
    assert mask[env.wait_action] and mask[0]


def test_invalid_action_is_a_penalised_wait():
    env = AssemblyEnv(PAPER, query="step", reward="makespan", invalid_action_penalty=5.0)
    env.reset(seed=0)
    for _ in range(3):  # every robot busy
        env.step(int(np.flatnonzero(env.action_masks()[:-1])[0]))
    assert not env.action_masks()[:-1].any()
    now = env.sim.now
    _, reward, terminated, truncated, info = env.step(0)
    assert info["invalid_action"] and reward == -5.0 - 1.0 and env.sim.now == now + 1
    for bad in (-1, env.n_actions, 10**9, np.array([2]), "x"):
        _, reward, *_ , info = env.step(bad)
        assert info["invalid_action"]


def test_event_mode_only_asks_when_a_decision_exists():
    env = AssemblyEnv(PAPER, query="event")
    env.reset(seed=0)
    while True:
        mask = env.action_masks()
        assert mask[:-1].any()  # an assignment is always possible when asked
        _, _, terminated, truncated, _ = env.step(int(np.flatnonzero(mask[:-1])[0]))
        if terminated or truncated:
            break
    assert terminated and env.sim.finished


def test_event_and_step_agree_on_the_same_decisions():
    step, event = AssemblyEnv(PAPER, query="step", reward="expanded"), AssemblyEnv(PAPER, query="event", reward="expanded")
    a_rewards, a_infos = run(step, GreedyPolicy(), seed=11)
    b_rewards, b_infos = run(event, GreedyPolicy(), seed=11)
    assert a_infos[-1]["makespan"] == b_infos[-1]["makespan"]
    assert sum(a_rewards) == pytest.approx(sum(b_rewards))
    assert len(b_rewards) < len(a_rewards)


def test_unstaffable_model_is_refused():
    text = "operation w;\nrobot r { can w = 1 s; }\njob j { plan { w } }\nstate { r.down = true; }\n"
    with pytest.raises(spdl.SpdlError) as error:
        AssemblyEnv(spdl.loads(text))
    assert error.value.diagnostics[0].code == "E604"


@pytest.mark.parametrize("query", ["step", "event"])
def test_running_out_of_energy_is_a_deadlock(query):
    model = spdl.loads("""
    operation w;
    robot r { energy = 3 J; can w = 1 s, energy(2 J); }
    job a { plan { w } }
    job b { plan { w } }
    """)
    env = AssemblyEnv(model, query=query)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(0)
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(env.wait_action)
    assert truncated and not terminated and info["deadlock"]
    assert env.action_masks()[env.wait_action]  # never an empty mask


def test_max_steps_truncates():
    env = AssemblyEnv(PAPER, query="step", max_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        _, _, terminated, truncated, _ = env.step(env.wait_action)
    assert truncated and not terminated


def test_observation_bounds_and_flat_form():
    env = AssemblyEnv(PAPER, observation="flat", projections=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    d = AssemblyEnv(PAPER, observation="dict", projections=True)
    dobs, _ = d.reset(seed=0)
    flat = np.concatenate([dobs[k].ravel() for k in ("robots", "queue", "distances", "projections", "progress")])
    assert np.array_equal(flat, obs)
    nodist = AssemblyEnv(PAPER, distances=False)
    assert "distances" not in nodist.observation_space.spaces


def test_continuity_reserves_the_robot():
    model = spdl.load(EXAMPLES / "block_and_post.spd")
    env = AssemblyEnv(model, durations="mean", query="event")
    env.reset(seed=0)
    # move_block, move_post by the gripper; then the gripper is reserved for weld_post
    env.step(0)  # move_block: gripper (option 0)
    env.step(0)  # move_post: gripper
    gripper = env.sim.robot_index["gripper"]
    assert env.sim.reserved[gripper] is not None
    _, _, terminated, _, info = env.step(int(np.flatnonzero(env.action_masks()[:-1])[0]))
    weld = info["schedule"].by_job()["weld_post"] if terminated else None
    assert weld is not None and weld.robots["grasp"] == "gripper"


def test_bad_arguments():
    for kwargs in ({"query": "x"}, {"observation": "x"}, {"reward": "x"}, {"jobs": "x"}, {"durations": "median"},
                   {"visible": 0}, {"max_options": 0}):
        with pytest.raises(ValueError):
            AssemblyEnv(PAPER, **kwargs)


def test_only_integers_are_actions():
    """A float is invalid even when integral (1.0 is not rounded to action 1), and so are bools,
    strings and arrays of more than one element; Python and numpy integers and one-element
    integer arrays are actions."""
    env = AssemblyEnv(PAPER, query="step", invalid_action_penalty=5.0)
    env.reset(seed=0)
    valid = np.flatnonzero(env.action_masks()[:-1])
    a = int(valid[valid > 0][0])  # a valid action other than 0 (False and 0.0 would be 0)
    for bad in (0.5, float(a), np.float32(a), np.float64(a), np.array(float(a)), True, False, np.bool_(True),
                str(a), np.array([a, a]), np.array([], dtype=np.int64), [a], None):
        env.reset(seed=0)
        _, _, _, _, info = env.step(bad)
        assert info["invalid_action"], repr(bad)
        assert env.sim.now == 1 and env.action_masks()[a], repr(bad)  # a penalised wait: nothing was assigned
    for good in (a, np.int64(a), np.uint8(a), np.array(a), np.array([a], dtype=np.int32)):
        env.reset(seed=0)
        _, _, _, _, info = env.step(good)
        assert not info["invalid_action"], repr(good)
        assert not env.action_masks()[a], repr(good)  # the job was assigned
