"""Imitation of a strong teacher, then PPO fine-tuning: a neural policy from the learned rule.

1. **Teacher**: a learned rule (``rule_search.py``; its JSON in results/runs/) acting in the env
   with event queries, on training projects (the env's samples, seeds >= 1000).
2. **Behaviour cloning**: a MaskablePPO ``MlpPolicy`` (128 x 128) on the env's full flat
   observation with the per-option projected completions (``projections=True``) is trained
   to maximise the log-probability of the teacher's actions under the action mask
   (cross-entropy), ``--epochs`` passes over ``--episodes`` teacher episodes.
3. **Fine-tuning**: MaskablePPO from the cloned weights, makespan reward, learning rate 1e-4,
   ``--steps`` env steps on 2 subprocess workers.

The cloned and the fine-tuned policies are saved as runs (``.zip`` + ``.json``) that
``train.py evaluate`` re-evaluates like any other.

    python examples/rl/imitate.py --teacher examples/rl/results/runs/rule-dist-event-cem-f11-s0.json --seed 0
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rule_search import LearnedRule  # noqa: E402
from train import RUNS, TEST, build_env, evaluate_model, make_venv  # noqa: E402

from spdl.gym.wrappers import SampledProjects  # noqa: E402


def spec_for(algo_tag: str) -> dict:
    return {"algo": "maskppo", "distances": True, "query": "event", "reward": "makespan", "state": "full",
            "projections": True, "variant": algo_tag}


def collect(teacher: LearnedRule, episodes: int, seed: int):
    env = SampledProjects(build_env(spec_for("bc")), seed)
    obs_list, actions, masks = [], [], []
    for _ in range(episodes):
        obs, _ = env.reset()
        while True:
            mask = env.unwrapped.action_masks()
            a = teacher(env)
            obs_list.append(obs)
            actions.append(a)
            masks.append(mask)
            obs, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
    return np.asarray(obs_list, dtype=np.float32), np.asarray(actions), np.asarray(masks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teacher", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--steps", type=int, default=50_000)
    args = parser.parse_args()
    import torch
    from sb3_contrib import MaskablePPO

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    meta = json.loads(args.teacher.read_text())
    teacher = LearnedRule(meta["weights"])
    started = time.perf_counter()
    obs, actions, masks = collect(teacher, args.episodes, 10_000 + args.seed)
    collect_s = time.perf_counter() - started
    print(f"{len(actions)} teacher decisions from {args.episodes} episodes in {collect_s:.0f} s", flush=True)

    spec = spec_for("bc")
    venv = make_venv(spec, args.seed, 2, "subproc")
    model = MaskablePPO("MlpPolicy", venv, n_steps=1024, batch_size=256, n_epochs=5, learning_rate=1e-4,
                        ent_coef=0.0, gamma=0.99, policy_kwargs=dict(net_arch=[128, 128]), seed=args.seed,
                        verbose=0, device="cpu")
    policy = model.policy
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)
    o, a, m = torch.as_tensor(obs), torch.as_tensor(actions), torch.as_tensor(masks)
    rng = np.random.default_rng(args.seed)
    t = time.perf_counter()
    for epoch in range(args.epochs):
        order = rng.permutation(len(a))
        losses, hits = [], 0
        for i in range(0, len(order), 256):
            idx = order[i:i + 256]
            _, log_prob, _ = policy.evaluate_actions(o[idx], a[idx], action_masks=m[idx].numpy())
            loss = -log_prob.mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        with torch.no_grad():
            dist = policy.get_distribution(o, action_masks=m.numpy())
            hits = int((dist.distribution.probs.argmax(dim=1) == a).sum())
        print(f"epoch {epoch}: loss {np.mean(losses):.3f}, agreement with the teacher {hits / len(a):.3f}", flush=True)
    bc_seconds = time.perf_counter() - t
    RUNS.mkdir(parents=True, exist_ok=True)

    def save(tag: str, seconds: float, steps: int, curve: list) -> None:
        s = spec_for(tag)
        name = f"maskppo-dist-event-makespan-{tag}-s{args.seed}"
        model.save(RUNS / f"{name}.zip")
        t0 = time.perf_counter()
        makespans = evaluate_model(model, s, TEST)
        data = {"name": name, "spec": s, "seed": args.seed, "timesteps": steps, "seconds": round(seconds, 1),
                "teacher": args.teacher.name, "teacher_decisions": len(actions), "teacher_episodes": args.episodes,
                "bc_epochs": args.epochs, "collect_seconds": round(collect_s, 1), "bc_seconds": round(bc_seconds, 1),
                "episodes": len(curve), "curve": curve, "test_projects": TEST, "test_makespans": makespans,
                "eval_seconds": round(time.perf_counter() - t0, 1), "torch": torch.__version__,
                "envs": 2, "vec": "subproc"}
        (RUNS / f"{name}.json").write_text(json.dumps(data, separators=(",", ":")))
        done = [x for x in makespans if x is not None]
        print(f"{name}: test mean {np.mean(done):.2f} ({len(done)}/100 finished)", flush=True)

    save("bc", collect_s + bc_seconds, 0, [])
    if args.steps > 0:
        from stable_baselines3.common.callbacks import BaseCallback

        class Curves(BaseCallback):
            def __init__(self):
                super().__init__()
                self.rows: list = []
                self.returns = np.zeros(2)

            def _on_step(self) -> bool:
                self.returns += np.asarray(self.locals["rewards"], dtype=float)
                for i, done in enumerate(self.locals["dones"]):
                    if done:
                        info = self.locals["infos"][i]
                        self.rows.append((self.num_timesteps, round(float(self.returns[i]), 4),
                                          float(info.get("makespan", np.nan))))
                        self.returns[i] = 0.0
                return True

        curves = Curves()
        t = time.perf_counter()
        model.learn(total_timesteps=args.steps, callback=curves)
        save("bc-ppo", time.perf_counter() - t, int(model.num_timesteps), curves.rows)
    venv.close()


if __name__ == "__main__":
    main()
