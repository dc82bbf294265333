"""The paper's configuration (spdl.gym.wrappers): eq. 5 and eq. 6 against hand-computed episodes,
the paper's state, the continuous-action wrapper, invalid choices without a mask."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from spdl.gym import AssemblyEnv
from spdl.gym.wrappers import ContinuousActions, PaperState, SampledProjects, paper_env, paper_state_indices

from .conftest import EXAMPLES

PAPER = EXAMPLES / "paper_rl.spd"
A, B, WAIT = 0, 1, 2


def tiny_paper_env(model, reward):
    # the paper's configuration on the tiny model: every time step, no mask, invalid = a wait, no penalty
    return paper_env(model, reward=reward, reward_scale=1.0, jobs="model", visible=1)


def hand_episode(model, reward):
    """t=0: j1 on a (runs 0..2; j2 enters the queue, t0 = 0); an impossible choice (j2 on a, busy):
    a wait of one tick, no penalty; wait 1 -> 2 (j1 completes at 2); j2 on b (travel 3: runs 5..9);
    waits to the end."""
    env = tiny_paper_env(model, reward)
    env.reset(seed=0)
    rewards, infos = [], []
    for action in (A, A, WAIT, B):
        _, r, terminated, _, info = env.step(action)
        rewards.append(r)
        infos.append(info)
    while not terminated:
        _, r, terminated, _, info = env.step(WAIT)
        rewards.append(r)
        infos.append(info)
    assert [i["invalid_action"] for i in infos[:4]] == [False, True, False, False]
    assert infos[-1]["makespan"] == 9.0 and len(rewards) == 4 + 7
    return rewards


def test_eq5_base_by_hand(tiny):
    # R_t = -sum_{i completed at t} (t - t0_i): j1 at t=2 (t0 = 0): -2; j2 at t=9 (t0 = 0): -9
    rewards = hand_episode(tiny, "base")
    assert rewards == [0, 0, -2, 0, 0, 0, 0, 0, 0, 0, -9]


def test_eq6_expanded_by_hand(tiny):
    # R_t = sum_{j assigned at t} (t_jw - t_jp) - sum_{i visible at t} (t - t0_i)
    # j1 on a at t=0: worst is b (4), projected a (2): +2.  The invalid choice at t=0 waits the tick t=0
    # with j2 visible for 0: 0.  The wait of tick t=1: j2 has waited 1: -1.  j2 on b at t=2: worst is b
    # (travel 3 + 4 = 7), projected b (7): 0.  Then the queue is empty: 0 per tick.
    rewards = hand_episode(tiny, "expanded")
    assert rewards == [2, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0]


def test_eq6_with_weights_on_its_two_parts(tiny):
    """The paper's future work: weights on eq. 6's parts. On the hand episode the assignment term is +2 at the
    first step and the queue term -1 at the third; (1, 1) is eq. 6 itself."""
    def episode(weights):
        env = paper_env(tiny, reward="expanded", reward_scale=1.0, jobs="model", visible=1, reward_weights=weights)
        env.reset(seed=0)
        rewards, terminated = [], False
        for action in (A, A, WAIT, B):
            _, r, terminated, _, _ = env.step(action)
            rewards.append(r)
        while not terminated:
            _, r, terminated, _, _ = env.step(WAIT)
            rewards.append(r)
        return rewards

    assert episode((1.0, 1.0)) == hand_episode(tiny, "expanded")
    assert episode((0.5, 3.0)) == [1.0, 0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0]
    assert episode((0.0, 1.0))[0] == 0 and episode((1.0, 0.0))[2] == 0
    with pytest.raises(ValueError, match="eq. \\(6\\)"):
        AssemblyEnv(tiny, reward="base", reward_weights=(1.0, 1.0))
    for bad in ((1.0,), (1.0, -1.0), (float("nan"), 1.0)):
        with pytest.raises(ValueError, match="two finite weights"):
            AssemblyEnv(tiny, reward="expanded", reward_weights=bad)


def test_eq6_on_the_paper_scenario_by_hand():
    # test-project-like start: robots at (9, 10) manipulator, (10, 10) jigging, (11, 10) walker; an
    # alignment job at (0, 19): t_jp for the jigging robot = travel 10 + 9, then 2 = 21; t_jw = the
    # walker's 11 + 9 + 10 = 30 (the manipulator's 9 + 9 + 10 = 28): eq. 6 gives 30 - 21 = 9 at once
    import spdl

    model = spdl.load(PAPER)
    text = """
model p { unit time = step; unit distance = cell; tick = 1 step; metric = manhattan; }
operation manipulation, alignment, locomotion;
robot manipulator { at = (9, 10); speed = 1 cell/step; can manipulation = 2 step; can alignment = 10 step; can locomotion = 5 step; }
robot jigging_robot { at = (10, 10); speed = 1 cell/step; can manipulation = 5 step; can alignment = 2 step; can locomotion = 10 step; }
robot walker { at = (11, 10); speed = 1 cell/step; can manipulation = 5 step; can alignment = 10 step; can locomotion = 2 step; }
job a1 { type = "Alignment"; at = (0, 19); plan { alignment } }
"""
    project = spdl.loads(text)
    env = paper_env(model, reward="expanded", reward_scale=1.0)
    env.reset(seed=0, options={"project": project})
    _, r, terminated, _, info = env.step(1)  # slot 0, option 1: the jigging robot
    assert r == 9 and info["assigned"] == ["a1"]
    # then every tick until it ends at 21: the queue is empty, nothing more
    total = 0.0
    while not terminated:
        _, r, terminated, _, info = env.step(env.unwrapped.wait_action)
        total += r
    assert total == 0 and info["makespan"] == 21.0
    env = paper_env(model, reward="base", reward_scale=1.0)
    env.reset(seed=0, options={"project": project})
    rewards = [env.step(1)[1]] + [env.step(env.unwrapped.wait_action)[1] for _ in range(21)]
    assert rewards[-1] == -21 and sum(rewards) == -21  # completed at 21, entered the queue at 0


def test_paper_env_is_the_papers_configuration():
    env = paper_env(PAPER)
    base = env.unwrapped
    assert base.query == "step" and base.reward_kind == "expanded" and base.invalid_action_penalty == 0.0
    assert base.travel and base.distances and isinstance(env, PaperState)
    # robots x types (current job) + slots x (present + types + waited) + robots x slots distances
    assert env.observation_space.shape == (3 * 3 + 3 * (1 + 3 + 1) + 3 * 3,)
    env = paper_env(PAPER, distances=False)
    assert not env.unwrapped.travel and env.observation_space.shape == (3 * 3 + 3 * 5,)


def test_paper_state_picks_the_papers_features(tiny):
    env = PaperState(AssemblyEnv(tiny, jobs="model", observation="flat", visible=2))
    full, _ = env.env.reset(seed=0)
    obs = env.observation(full)
    dict_env = AssemblyEnv(tiny, jobs="model", visible=2)
    d, _ = dict_env.reset(seed=0)
    nt = len(dict_env.types)
    expected = np.concatenate([d["robots"][:, 4:4 + nt].ravel(),
                               np.concatenate([d["queue"][:, :1 + nt], d["queue"][:, -1:]], axis=1).ravel(),
                               d["distances"].ravel()])
    np.testing.assert_array_equal(obs, expected)
    assert len(paper_state_indices(env)) == len(obs)
    with pytest.raises(ValueError):
        PaperState(AssemblyEnv(tiny, jobs="model"))


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped")
@pytest.mark.parametrize("valid_only", [True, False])
def test_continuous_wrapper_passes_check_env(valid_only):
    env = paper_env(PAPER, continuous=True, valid_only=valid_only)
    check_env(env.unwrapped, skip_render_check=True)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (10,) and env.action_space.dtype == np.float32


def test_continuous_argmax_over_valid_actions(tiny):
    env = ContinuousActions(AssemblyEnv(tiny, jobs="model", visible=1))
    env.reset(seed=0)
    assert env.action(np.array([0.1, 0.9, -1.0])) == B
    env.step(np.array([1.0, 0.0, 0.0]))  # j1 on a
    # a is busy: its high score is passed over for b (valid); NaN counts as -inf
    assert env.action(np.array([1.0, 0.5, -0.5])) == B
    assert env.action(np.array([np.nan, -0.9, -0.5])) == WAIT
    unmasked = ContinuousActions(AssemblyEnv(tiny, jobs="model", visible=1), valid_only=False)
    unmasked.reset(seed=0)
    unmasked.step(np.array([1.0, 0.0, 0.0]))
    assert unmasked.action(np.array([1.0, 0.5, -0.5])) == A  # invalid: the env makes it a wait
    *_, info = unmasked.step(np.array([1.0, 0.5, -0.5]))
    assert info["invalid_action"]


def test_sampled_projects_stay_out_of_the_test_range():
    env = SampledProjects(paper_env(PAPER), seed=3)
    for _ in range(5):
        env.reset()
        assert env.unwrapped._project_seed >= 1000
