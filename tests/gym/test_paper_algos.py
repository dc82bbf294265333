"""Every algorithm of the paper runs on its configuration (a few hundred steps each; the rl extra)."""

from __future__ import annotations

import numpy as np
import pytest
from extras import require_extra

require_extra("stable_baselines3")
pytestmark = pytest.mark.extra

from spdl.gym.wrappers import paper_env  # noqa: E402

from .conftest import EXAMPLES  # noqa: E402


@pytest.mark.parametrize("algo", ["PPO", "A2C", "DDPG", "SAC", "TD3"])
def test_paper_algorithms_run(algo):
    import stable_baselines3
    import torch

    torch.set_num_threads(1)
    continuous = algo in ("DDPG", "SAC", "TD3")
    env = paper_env(EXAMPLES / "paper_rl.spd", continuous=continuous, max_steps=100)
    cls = getattr(stable_baselines3, algo)
    kwargs = dict(learning_starts=50, batch_size=32, buffer_size=1000) if continuous else {}
    if algo == "PPO":
        kwargs = dict(n_steps=128, batch_size=64, n_epochs=1)
    model = cls("MlpPolicy", env, seed=0, device="cpu", policy_kwargs=dict(net_arch=[16, 16]), **kwargs)
    model.learn(total_timesteps=200)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action if continuous else int(action))
    _, reward, *_ = env.step(action if continuous else int(action))
    assert np.isfinite(reward)
