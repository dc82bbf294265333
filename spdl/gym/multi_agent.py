"""``AssemblyParallelEnv``: one agent per robot, a PettingZoo ``ParallelEnv`` (docs/backends/gym.md).

It wraps the single-agent :class:`spdl.gym.env.AssemblyEnv` and applies a joint action as a
sequence of that env's own steps, so the rules, the masks, the rewards and the randomness are the
single-agent env's, not a second implementation of them:

* every robot of the model is an agent (its name is the agent id), in ``agents`` for the whole
  episode (PettingZoo's parallel API does not let an agent leave and come back). At a decision point a
  robot *acts* when it is in some valid option of the single-agent mask (idle — or committable, with
  ``commit="early"`` — and the rules allow a visible job with it); the others have only ``wait``;
* an agent's action is the single-agent encoding, ``slot * K + option`` (the visible slot at the
  decision point, the job's option) or ``wait`` (the last); its mask allows an assignment exactly when
  the single-agent mask does and the option includes the robot, and ``wait`` always (a robot that passes
  is not the env waiting);
* **conflicts**, deterministically: an option is carried out only when every one of its robots chose it
  (no robot is drafted by another's choice); the options so agreed are carried out in agent order (model
  order of their first robot), each only if the single-agent mask still allows it after the earlier ones
  (two agreements on one job: the first wins). A choice not carried out is ``dropped`` (in its info);
* **time**: a joint action that carries out some assignment takes no time (as a single-agent assignment:
  every robot left idle is asked again, with the new queue); one that carries out none is the
  single-agent env's ``wait`` (one tick, or to the next event) — where that env offers no wait (event
  queries, nothing running) it is its invalid wait: the penalty and one tick (``invalid_wait`` in the infos);
* jobs without robots (no agent can choose them) are started by the env as soon as the single-agent mask
  allows, in queue order, before the agents are asked;
* the reward is the team's: the sum of the single-agent env's rewards of the steps a joint action made
  (so a return is the single-agent return of the same decisions), less ``invalid_action_penalty`` for an
  agent whose own action was masked out (treated as its ``wait``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

try:
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - the marl extra is missing
    raise ImportError("spdl.gym.multi_agent needs PettingZoo: pip install 'spdl[marl]'") from exc

from spdl import ir
from spdl.gym.env import AssemblyEnv

RENDER_MODES = ("ansi", "human")


def _as_action(action: Any) -> int:
    """An integer action as the single-agent env accepts one; ``-1`` for anything else (invalid, not rounded)."""
    if isinstance(action, bool | np.bool_):
        return -1
    if isinstance(action, int | np.integer):
        return int(action)
    if isinstance(action, np.ndarray) and action.size == 1 and np.issubdtype(action.dtype, np.integer):
        return int(action.reshape(-1)[0])
    return -1


class AssemblyParallelEnv(ParallelEnv):
    """One agent per robot on the single-agent env's simulator (the module docstring; docs/backends/gym.md).

    ``model`` and every keyword but ``max_steps`` and ``render_mode`` are :class:`AssemblyEnv`'s
    (``query``, ``reward``, ``observation``, ``jobs``, ``commit``, ...). ``max_steps`` truncates after that many
    joint steps. ``self.env`` is the wrapped single-agent env (its ``sim``, ``project``, ``schedule()``).
    """

    metadata = {"name": "spdl_assembly_v0", "render_modes": list(RENDER_MODES), "is_parallelizable": True}

    def __init__(self, model: ir.Model | str | Path, *, max_steps: int | None = None,
                 render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {', '.join(RENDER_MODES)} or None")
        if max_steps is not None and max_steps < 1:
            raise ValueError("max_steps must be at least 1")
        # the single-agent env renders nothing itself: one joint step is several of its steps
        self.env = AssemblyEnv(model, **kwargs)
        self.render_mode = render_mode
        self.max_steps = max_steps
        sim = self.env.sim
        self.possible_agents: list[str] = [robot.name for robot in sim.robots]
        self.agents: list[str] = []
        self.agent_index = {name: r for r, name in enumerate(self.possible_agents)}
        self.n_actions = self.env.n_actions
        self.wait_action = self.env.wait_action
        R = len(self.possible_agents)
        inner = self.env.observation_space
        if isinstance(inner, spaces.Dict):
            own: spaces.Space = spaces.Dict({**inner.spaces, "agent": spaces.Box(0.0, 1.0, shape=(R,),
                                                                                 dtype=np.float32)})
        else:
            assert isinstance(inner, spaces.Box) and inner.shape is not None  # the flat observation
            own = spaces.Box(0.0, 1.0, shape=(inner.shape[0] + R,), dtype=np.float32)
        mask_space = spaces.Box(0, 1, shape=(self.n_actions,), dtype=np.int8)
        #: one space object per agent, the same at every call (PettingZoo's test checks identity)
        self.observation_spaces = {name: spaces.Dict({"observation": own, "action_mask": mask_space})
                                   for name in self.possible_agents}
        self.action_spaces = {name: spaces.Discrete(self.n_actions) for name in self.possible_agents}
        #: the single-agent observation: what :meth:`state` returns (a centralised critic's view)
        self.state_space = inner
        self._onehot = np.eye(R, dtype=np.float32)
        self._masks = np.zeros((R, self.n_actions), dtype=np.int8)
        self._visible: list[int] = []
        self._inner_obs: Any = None
        self._last_info: dict[str, Any] = {}
        self._reset_done = False
        #: the reward of what a reset started (jobs without robots): the first step's
        self._pending_reward = 0.0
        self.steps = 0
        #: the single-agent actions of the episode so far, in order (a replay in an AssemblyEnv repeats it)
        self.actions: list[int] = []

    # ------------------------------------------------------------------ PettingZoo API
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: the single-agent env's reset (``seed``; ``options``: ``project_seed``, ``project``,
        ``charges``), then the jobs without robots it may start."""
        self._inner_obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            for r, name in enumerate(self.possible_agents):
                self.action_spaces[name].seed(seed + r)
        self._last_info = info
        self._reset_done = True
        self.steps = 0
        self.actions = []
        self._pending_reward = 0.0
        record = self._new_record()
        done = self._start_robot_free(record)
        self._pending_reward = record["reward"]
        self.agents = [] if done else list(self.possible_agents)
        self._decision_point()
        team = self._team_info(record)
        del team["team_reward"]  # (the reward of what the reset started is the first step's)
        infos = {name: {**team, "acting": bool(self._masks[r, : self.wait_action].any())}
                 for r, name in enumerate(self.possible_agents)}
        return self._observations(), infos

    def step(self, actions: dict[str, Any]):
        """Apply a joint action (the module docstring says how); a missing agent's action is ``wait``."""
        if not self._reset_done:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            return {}, {}, {}, {}, {}
        env = self.env
        sim = env.sim
        self.steps += 1
        R = len(self.possible_agents)
        wait = self.wait_action
        K = env.options_per_slot
        record = self._new_record()
        record["reward"] = self._pending_reward
        self._pending_reward = 0.0
        invalid = [False] * R
        chosen: dict[int, tuple[int, int]] = {}  # robot -> (job, option index)
        for name in self.agents:
            r = self.agent_index[name]
            a = _as_action(actions.get(name, wait))
            if not (0 <= a < self.n_actions) or not self._masks[r, a]:
                invalid[r] = True
            elif a != wait:
                slot, k = divmod(a, K)
                chosen[r] = (self._visible[slot], k)
        taken = [False] * R
        done = False
        now = sim.now
        assigned = False
        for r in sorted(chosen):
            j, k = chosen[r]
            option = sim.jobs[j].options[k]
            if r != min(option.robots) or any(chosen.get(q) != (j, k) for q in option.robots):
                continue  # carried out with its first robot, and only when every robot of it agreed
            if done or sim.now != now:  # over, or the single-agent env ran the clock: nothing more is possible now
                break
            single = env.action_for(j, k)  # (its slot now: earlier assignments moved the queue up)
            if single is None or not env.action_masks()[single]:
                continue  # an earlier agreement took the job or what this option needs
            done = self._inner_step(single, record)
            assigned = True
            for q in option.robots:
                taken[q] = True
        if not assigned and not done:
            record["invalid_wait"] = not bool(env.action_masks()[wait])
            done = self._inner_step(wait, record)  # nothing carried out: the joint action is a wait
        if not done:
            done = self._start_robot_free(record)
        terminated = sim.finished
        truncated = bool(not terminated and (done or (self.max_steps is not None and self.steps >= self.max_steps)))
        self._decision_point()
        team = self._team_info(record)
        if self._last_info.get("deadlock") and truncated:
            team["deadlock"] = True
            team["deadlock_reason"] = self._last_info.get("deadlock_reason")
        penalty = self.env.invalid_action_penalty
        names = list(self.agents)
        observations = self._observations()
        rewards = {name: record["reward"] - (penalty if invalid[self.agent_index[name]] else 0.0) for name in names}
        terminations = dict.fromkeys(names, terminated)
        truncations = dict.fromkeys(names, truncated)
        infos = {}
        for name in names:
            r = self.agent_index[name]
            infos[name] = {**team, "acting": bool(self._masks[r, :wait].any()), "invalid_action": invalid[r],
                           "taken": taken[r], "dropped": r in chosen and not taken[r]}
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            print(self.env.render_text())
        return observations, rewards, terminations, truncations, infos

    def state(self) -> Any:
        """The single-agent observation of the current state (every agent's view without the agent)."""
        return self._inner_obs

    def render(self) -> str | None:
        if self.render_mode == "ansi":
            return self.env.render_text()
        if self.render_mode == "human":
            print(self.env.render_text())
        return None

    def close(self) -> None:
        self.env.close()

    # ------------------------------------------------------------------ helpers
    def action_masks(self) -> dict[str, np.ndarray]:
        """Each agent's mask now (``int8``, the last entry ``wait``)."""
        return {name: self._masks[r].copy() for r, name in enumerate(self.possible_agents)}

    def acting(self) -> list[str]:
        """The agents with a valid assignment now (the others may only wait)."""
        return [name for r, name in enumerate(self.possible_agents) if self._masks[r, : self.wait_action].any()]

    def _new_record(self) -> dict[str, Any]:
        return {"reward": 0.0, "actions": [], "assigned": [], "completed": [], "elapsed": 0, "invalid_wait": False}

    def _inner_step(self, action: int, record: dict[str, Any]) -> bool:
        """One single-agent step, its reward and what it did added to ``record``; whether the episode is over."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._inner_obs = obs
        self._last_info = info
        self.actions.append(action)
        record["reward"] += float(reward)
        record["actions"].append(action)
        record["assigned"].extend(info["assigned"])
        record["completed"].extend(info["completed"])
        record["elapsed"] += info["elapsed"]
        return bool(terminated or truncated)

    def _start_robot_free(self, record: dict[str, Any]) -> bool:
        """Start every job without robots the single-agent mask allows, in queue order (no agent can choose
        one); whether the episode is over."""
        env = self.env
        sim = env.sim
        K = env.options_per_slot
        while not sim.finished:
            mask = env.action_masks()
            for a in np.flatnonzero(mask[: self.wait_action]):
                slot, k = divmod(int(a), K)
                if not sim.jobs[sim.visible[slot]].options[k].robots:
                    if self._inner_step(int(a), record):
                        return True
                    break
            else:
                return False
        return True

    def _decision_point(self) -> None:
        """Each robot's mask from the single-agent one: its assignments are the valid options it is in; ``wait``
        always (a robot's wait is not the env's: that is every robot waiting, or nothing agreed)."""
        env = self.env
        sim = env.sim
        wait = self.wait_action
        K = env.options_per_slot
        mask = env.action_masks()
        masks = np.zeros_like(self._masks)
        self._visible = list(sim.visible)
        for a in np.flatnonzero(mask[:wait]):
            slot, k = divmod(int(a), K)
            for r in sim.jobs[self._visible[slot]].options[k].robots:
                masks[r, a] = 1
        masks[:, wait] = 1
        self._masks = masks

    def _observations(self) -> dict[str, dict[str, Any]]:
        inner = self._inner_obs
        out = {}
        for name in self.agents or self.possible_agents:
            r = self.agent_index[name]
            if isinstance(inner, dict):
                observation: Any = {**inner, "agent": self._onehot[r].copy()}
            else:
                observation = np.concatenate([inner, self._onehot[r]])
            out[name] = {"observation": observation, "action_mask": self._masks[r].copy()}
        return out

    def _team_info(self, record: dict[str, Any]) -> dict[str, Any]:
        """What every agent's info shares: the clock, the single-agent steps made and what they did."""
        sim = self.env.sim
        info: dict[str, Any] = {"time": sim.now * sim.tick, "ticks": sim.now, "actions": list(record["actions"]),
                                "assigned": list(record["assigned"]), "completed": list(record["completed"]),
                                "elapsed": record["elapsed"], "invalid_wait": record["invalid_wait"],
                                "team_reward": record["reward"]}
        if sim.finished:
            info["makespan"] = sim.makespan() * sim.tick
            schedule = self._last_info.get("schedule")
            info["schedule"] = sim.schedule() if schedule is None else schedule
        return info
