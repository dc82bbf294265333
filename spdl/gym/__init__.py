"""The Gymnasium backend: any ``.spd`` model as a reinforcement-learning environment.

Importing this package registers ``spdl/Assembly-v0``::

    import gymnasium
    import spdl.gym  # noqa: F401  (registers the environment)

    env = gymnasium.make("spdl/Assembly-v0", model="examples/paper_rl.spd", query="event")

Gymnasium 1.x no longer loads plugins through entry points, so the import is
needed; ``gymnasium.make("spdl.gym:spdl/Assembly-v0", ...)`` does it for you.
docs/backends/gym.md describes the semantics, spaces and rewards.

The classes are imported on first use, so ``spdl.backends`` (which registers the
``gym`` compile target from :mod:`spdl.backends.gym_target`) does not import Gymnasium at all,
and ``spdl.gym`` imports PettingZoo only for ``AssemblyParallelEnv`` (one agent per robot, the
``marl`` extra).
"""

from __future__ import annotations

import importlib

import gymnasium

ENV_ID = "spdl/Assembly-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="spdl.gym.env:AssemblyEnv")

_LAZY = {
    "AssemblyEnv": "spdl.gym.env",
    "load_model": "spdl.gym.env",
    "Policy": "spdl.gym.policies",
    "RandomPolicy": "spdl.gym.policies",
    "GreedyPolicy": "spdl.gym.policies",
    "ECTPolicy": "spdl.gym.policies",
    "ReplayPolicy": "spdl.gym.policies",
    "make_policy": "spdl.gym.policies",
    "REWARDS": "spdl.gym.rewards",
    "StepRecord": "spdl.gym.rewards",
    "simulate": "spdl.gym.simulate",
    "run_episode": "spdl.gym.simulate",
    "replay": "spdl.gym.simulate",
    # one agent per robot; PettingZoo (the marl extra) is imported only when this is asked for
    "AssemblyParallelEnv": "spdl.gym.multi_agent",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'spdl.gym' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + list(_LAZY))


__all__ = ["ENV_ID", *_LAZY]
