"""A short MaskablePPO run (the ``rl`` extra); skipped when sb3-contrib is not installed."""

from __future__ import annotations

import numpy as np
import pytest
from extras import require_extra

require_extra("sb3_contrib")
pytestmark = pytest.mark.extra

from sb3_contrib import MaskablePPO  # noqa: E402
from sb3_contrib.common.maskable.evaluation import evaluate_policy  # noqa: E402

from spdl.gym import AssemblyEnv  # noqa: E402

from .conftest import EXAMPLES  # noqa: E402


@pytest.mark.parametrize("observation,policy", [("flat", "MlpPolicy"), ("dict", "MultiInputPolicy")])
def test_maskable_ppo_smoke(observation, policy):
    import torch

    torch.set_num_threads(1)
    env = AssemblyEnv(EXAMPLES / "paper_rl.spd", query="event", observation=observation, reward="makespan",
                      reward_scale=0.01)
    model = MaskablePPO(policy, env, n_steps=256, batch_size=64, n_epochs=2, seed=0, verbose=0, device="cpu")
    model.learn(total_timesteps=2048)
    obs, _ = env.reset(seed=123)
    action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
    assert env.action_masks()[int(action)]
    mean, _ = evaluate_policy(model, env, n_eval_episodes=2, use_masking=True)
    assert np.isfinite(mean)
