"""Wrappers of :class:`spdl.gym.AssemblyEnv` for the paper's RL experiment (docs/experiments.md).

``ContinuousActions`` — a ``Box`` action space for the paper's continuous-action
algorithms (DDPG, SAC, TD3). The action is one score in ``[-1, 1]`` per discrete
action of the env (every visible slot x option, then ``wait``); the env carries out
the discrete action of the highest score. With ``valid_only=True`` (default) the
argmax runs over the actions valid now (the env's action mask), so a score vector
never yields an invalid action; with ``valid_only=False`` it runs over every action
and an invalid choice is handled by the env as any invalid action is (a ``wait``,
minus ``invalid_action_penalty``; docs/backends/gym.md). A score that is not a
finite number counts as ``-inf``; ties go to the lowest action index.

``PaperState`` — the paper's state ("what jobs the robots were working on, what
jobs were in the queue, how long those jobs had been in the queue, and, when
applicable, the distance between those jobs"), cut from the env's flat
observation: per robot the one-hot type of the job it is doing (all zero when
idle), per visible slot ``present`` and the one-hot type of its job, then each
slot's time in the queue (``w / (w + T)``), then, when the env has them, the robot
-> visible job distances. Left out: the idle/busy/down/reserved flags, the robots'
projected remaining time (the paper lists "direct information about how long
robots were working" as a variation, not part of the two reported
configurations), locations and progress.

``paper_env`` — the env as the paper ran it: the policy queried every time step,
eq. (5) or (6), the paper's state, no action mask. The paper does not say what
happens when the policy picks an impossible assignment; here (an interpretation)
it is a ``wait`` of one tick with no extra penalty (``invalid_action_penalty=0``):
the tick's own reward (eq. 6's queue term) is the only cost.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    from spdl.gym.env import AssemblyEnv

#: reward scales used in the experiment (the paper gives none; PPO's value function wants O(1) returns)
REWARD_SCALES = {"base": 0.001, "expanded": 0.001, "makespan": 0.01, "sparse": 0.01}


def _assembly(env: gym.Env) -> AssemblyEnv:
    """The :class:`~spdl.gym.env.AssemblyEnv` under ``env``'s wrappers (to the type checker)."""
    return cast("AssemblyEnv", env.unwrapped)


class ContinuousActions(gym.ActionWrapper):
    """Scores per discrete action in ``[-1, 1]``; the env carries out the argmax (over valid actions by default)."""

    def __init__(self, env: gym.Env, valid_only: bool = True):
        super().__init__(env)
        n = int(_assembly(env).n_actions)
        self.valid_only = valid_only
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)

    def action(self, action: Any) -> int:
        scores = np.asarray(action, dtype=np.float64).reshape(-1)
        scores = np.where(np.isfinite(scores), scores, -np.inf)
        if self.valid_only:
            mask = _assembly(self.env).action_masks()
            scores = np.where(mask, scores, -np.inf)
            if not np.isfinite(scores).any():  # every valid score was NaN: the first valid action
                return int(np.flatnonzero(mask)[0])
        return int(np.argmax(scores))

    def action_masks(self) -> np.ndarray:
        return _assembly(self.env).action_masks()


def paper_state_indices(env: gym.Env) -> np.ndarray:
    """Indices of the paper's state in the env's flat observation (docs/backends/gym.md's layout)."""
    base = _assembly(env)
    if base.observation_kind != "flat":
        raise ValueError("PaperState needs observation='flat'")
    obs = base._obs
    nt = obs.n_types
    R, V = base.sim.n_robots, base.visible
    out: list[int] = []
    for r in range(R):  # robot row: idle, busy, down, reserved, type one-hot, remaining, location
        row = r * obs.robot_width
        out.extend(range(row + 4, row + 4 + nt))
    queue = R * obs.robot_width
    for s in range(V):  # slot row: present, type one-hot, location, waited
        row = queue + s * obs.slot_width
        out.extend(range(row, row + 1 + nt))
        out.append(row + obs.slot_width - 1)
    if obs.distances:
        at = queue + V * obs.slot_width
        out.extend(range(at, at + R * V))
    return np.asarray(out, dtype=np.int64)


class PaperState(gym.ObservationWrapper):
    """The paper's state vector (module docstring), cut from a flat observation."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.indices = paper_state_indices(env)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(len(self.indices),), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32)[self.indices]

    def action_masks(self) -> np.ndarray:
        return _assembly(self.env).action_masks()


def paper_env(model: Any, *, distances: bool = True, reward: str = "expanded", query: str = "step",
              state: str = "paper", continuous: bool = False, valid_only: bool = False,
              reward_scale: float | None = None, invalid_action_penalty: float = 0.0,
              max_steps: int | None = 1500, **extra: Any) -> gym.Env:
    """The paper's configuration (module docstring); each argument moves one factor away from it.

    ``distances``: robots travel and the state has the robot -> job distances (the paper's
    second environment) or neither; ``reward``: ``"expanded"`` (eq. 6), ``"base"`` (eq. 5),
    ``"makespan"``; ``query``: ``"step"`` (the paper) or ``"event"``; ``state``: ``"paper"`` or
    ``"full"`` (every feature of the env's flat observation); ``continuous``: the
    :class:`ContinuousActions` wrapper (``valid_only`` as there; default: no mask, as the paper).
    Whether an agent uses the action mask is the learner's business (MaskablePPO calls
    ``action_masks()``; PPO and the others do not). ``max_steps`` truncates an episode whose agent
    keeps choosing impossible actions.
    """
    from spdl.gym.env import AssemblyEnv

    scale = REWARD_SCALES.get(reward, 1.0) if reward_scale is None else reward_scale
    env: gym.Env = AssemblyEnv(model, query=query,
                               observation="flat", reward=reward, reward_scale=scale, travel=distances,
                               distances=distances, invalid_action_penalty=invalid_action_penalty,
                               max_steps=max_steps, **extra)
    if state == "paper":
        env = PaperState(env)
    elif state != "full":
        raise ValueError(f"state must be 'paper' or 'full', not {state!r}")
    if continuous:
        env = ContinuousActions(env, valid_only=valid_only)
    return env


class SampledProjects(gym.Wrapper):
    """Every reset runs a new project of the env's scenario whose seed is drawn from ``[low, 2^31)`` by a
    generator seeded with ``seed`` (an experiment keeps its test projects out of that range)."""

    def __init__(self, env: gym.Env, seed: int, low: int = 1000):
        super().__init__(env)
        self.rng = np.random.default_rng(seed)
        self.low = low

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = {**(options or {}), "project_seed": int(self.rng.integers(self.low, 2**31 - 1))}
        return self.env.reset(seed=seed, options=options)

    def action_masks(self) -> np.ndarray:
        return _assembly(self.env).action_masks()
