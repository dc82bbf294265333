"""The paper's RL experiment on spdl's Gymnasium backend: MaskablePPO without and with distances.

Configurations (examples/paper_rl.spd: 50-job projects, 3 visible, Table 2 times):

* ``no-distances`` — robots do not travel and the observation has no distances
  (the paper's first, "simple" environment);
* ``distances``    — robots travel at 1 cell/step and the observation has the
  robot-to-job distances (the paper's configuration where PPO failed);
* ``projections``  — as ``distances``, plus the projected completion of every
  option in the observation (an extra of spdl's env, not in the paper).

Each is trained with MaskablePPO (sb3-contrib) in event query mode for a wall-clock
budget, on projects whose seeds are drawn from [1000, 2^31), and evaluated on
100 fixed test projects (project seeds 0..99, disjoint by construction) against
random, greedy and ECT (the env's policies, 3 visible jobs) and CP-SAT offline
(full knowledge, replayed). Results go to examples/rl/results/, the table and
the training curves to docs/experiments.md and docs/img/.

    python examples/rl/train.py train --config distances --minutes 10
    python examples/rl/train.py baselines --time-limit 5
    python examples/rl/train.py report
    python examples/rl/train.py all            # everything, in that order
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np

from spdl.gym import AssemblyEnv, ECTPolicy, GreedyPolicy, RandomPolicy, ReplayPolicy
from spdl.gym.simulate import finish_episode, run_episode

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper_rl.spd"
RESULTS = ROOT / "examples" / "rl" / "results"
IMG = ROOT / "docs" / "img"
DOC = ROOT / "docs" / "experiments.md"
TEST_SEEDS = range(100)
TRAIN_SEED_LOW = 1000

CONFIGS = {
    "no-distances": dict(travel=False, distances=False, projections=False),
    "distances": dict(travel=True, distances=True, projections=False),
    "projections": dict(travel=True, distances=True, projections=True),
}
#: the rewards the agent can be trained on, with their scales (``makespan`` is the default; docs/experiments.md)
REWARDS = {"makespan": 0.01, "expanded": 0.001}
REWARD = dict(reward="makespan", reward_scale=REWARDS["makespan"])


def make_env(config: str, reward: str = "makespan", **extra) -> AssemblyEnv:
    settings = {"reward": reward, "reward_scale": REWARDS[reward], **extra}
    return AssemblyEnv(PAPER, query="event", observation="flat", **CONFIGS[config], **settings)


def run_name(config: str, reward: str) -> str:
    return config if reward == "makespan" else f"{config}-{reward}"


class TrainingProjects(gymnasium.Wrapper):
    """Every reset samples a project whose seed is >= TRAIN_SEED_LOW (the test seeds are below)."""

    def __init__(self, env, seed: int):
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def reset(self, *, seed=None, options=None):
        options = {**(options or {}), "project_seed": int(self.rng.integers(TRAIN_SEED_LOW, 2**31 - 1))}
        return self.env.reset(seed=seed, options=options)

    def action_masks(self):
        return self.env.unwrapped.action_masks()


def train(config: str, minutes: float, max_steps: int, seed: int = 0, reward: str = "makespan") -> None:
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    env = TrainingProjects(make_env(config, reward), seed)
    name = run_name(config, reward)

    class Curves(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows: list[tuple[int, float, float]] = []
            self.returns = 0.0
            self.started = time.perf_counter()

        def _on_step(self) -> bool:
            self.returns += float(self.locals["rewards"][0])
            info = self.locals["infos"][0]
            if self.locals["dones"][0]:
                self.rows.append((self.num_timesteps, round(self.returns, 4), float(info.get("makespan", np.nan))))
                self.returns = 0.0
            return time.perf_counter() - self.started < minutes * 60

    curves = Curves()
    model = MaskablePPO("MlpPolicy", env, n_steps=2048, batch_size=256, n_epochs=5, learning_rate=3e-4, gamma=0.99,
                        ent_coef=0.01, policy_kwargs=dict(net_arch=[128, 128]), seed=seed, verbose=0, device="cpu")
    started = time.perf_counter()
    model.learn(total_timesteps=max_steps, callback=curves)
    seconds = time.perf_counter() - started
    RESULTS.mkdir(parents=True, exist_ok=True)
    model.save(RESULTS / f"ppo-{name}.zip")
    makespans = evaluate_model(model, config)
    data = {"config": config, "reward": reward, "env": {**CONFIGS[config], "reward": reward, "reward_scale": REWARDS[reward],
                                                        "query": "event"}, "timesteps": model.num_timesteps,
            "seconds": seconds, "episodes": len(curves.rows), "curve": curves.rows, "test_makespans": makespans}
    (RESULTS / f"ppo-{name}.json").write_text(json.dumps(data, separators=(",", ":")))
    print(f"{name}: {model.num_timesteps} steps in {seconds:.0f} s, test mean makespan {np.mean(makespans):.1f}")


def evaluate_model(model, config: str) -> list[float]:
    env = make_env(config)
    out = []
    for s in TEST_SEEDS:
        obs, _ = env.reset(seed=0, options={"project_seed": s})
        while True:
            action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            if terminated or truncated:
                break
        out.append(float(info["makespan"]) if terminated else float("nan"))
    return out


def baselines(time_limit: float, configs=("no-distances", "distances")) -> None:
    """Random, greedy, ECT (3 visible) and CP-SAT offline on the test projects, per configuration."""
    from spdl.backends import cpsat
    from spdl.diagnostics import SpdlError
    from spdl.scheduling.dispatch import dispatch

    for config in configs:
        env = make_env(config)
        rows: dict[str, list] = {}
        for policy in (RandomPolicy(0), GreedyPolicy(), ECTPolicy()):
            rows[policy.name] = [run_episode(env, policy, seed=0, options={"project_seed": s}).makespan for s in TEST_SEEDS]
        full = make_env(config, visible=50)
        rows["cpsat"], rows["cpsat_lower_bound"], rows["cpsat_status"] = [], [], []
        started = time.perf_counter()
        for s in TEST_SEEDS:
            full.reset(seed=0, options={"project_seed": s})
            try:
                schedule = cpsat.solve(full.project, cpsat.Options(time_limit=time_limit, workers=1, seed=0))
                status, bound = schedule.status, schedule.lower_bound
            except SpdlError:  # no CP-SAT solution in time: its warm start (offline ECT) stands in
                schedule, status, bound = dispatch(full.project, "ect"), "no solution (offline ECT)", None
            policy = ReplayPolicy(schedule)
            policy.reset(full)
            rows["cpsat"].append(finish_episode(full, policy).makespan)
            rows["cpsat_lower_bound"].append(bound)
            rows["cpsat_status"].append(status)
        print(f"{config}: cpsat {np.mean(rows['cpsat']):.1f} in {time.perf_counter() - started:.0f} s; "
              + ", ".join(f"{k} {np.mean(v):.1f}" for k, v in rows.items() if k in ("random", "greedy", "ect")), flush=True)
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / f"baselines-{config}.json").write_text(json.dumps({"time_limit": time_limit, "results": rows}))


def report() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    IMG.mkdir(parents=True, exist_ok=True)
    lines = ["| environment | policy | mean makespan | std | min | max | vs greedy |", "|---|---|---|---|---|---|---|"]
    for env_config in ("no-distances", "distances"):
        base = json.loads((RESULTS / f"baselines-{env_config}.json").read_text())
        rows = base["results"]
        greedy = np.mean(rows["greedy"])
        solved = sum(1 for st in rows["cpsat_status"] if st in ("optimal", "feasible"))
        table: dict[str, list] = {name: rows[name] for name in ("random", "greedy", "ect")}
        table[f"CP-SAT offline, replayed ({base['time_limit']:g} s; {solved}/{len(rows['cpsat'])} solved)"] = rows["cpsat"]
        table["CP-SAT lower bound"] = [b for b in rows["cpsat_lower_bound"] if b is not None]
        runs = sorted(RESULTS.glob("ppo-*.json"))
        for path in runs:
            ppo = json.loads(path.read_text())
            belongs = ppo["config"] == env_config or (env_config == "distances" and ppo["config"] == "projections")
            if not belongs:
                continue
            extra = " + projections" if ppo["config"] == "projections" else ""
            label = (f"MaskablePPO{extra}, {ppo.get('reward', 'makespan')} reward "
                     f"({ppo['timesteps'] // 1000}k steps, {ppo['seconds'] / 60:.0f} min)")
            table[label] = ppo["test_makespans"]
            _curves(plt, ppo, rows, path.stem.removeprefix("ppo-"))
        for name, values in table.items():
            a = np.asarray(values, dtype=float)
            lines.append(f"| {env_config} | {name} | {a.mean():.1f} | {a.std(ddof=1):.1f} | {a.min():.0f} | {a.max():.0f} | "
                         f"{100 * (a.mean() - greedy) / greedy:+.1f} % |")
    table_text = "\n".join(lines)
    text = DOC.read_text(encoding="utf-8")
    start, end = "<!-- results:start -->", "<!-- results:end -->"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        DOC.write_text(f"{head}{start}\n{table_text}\n{end}{tail}", encoding="utf-8")
    print(table_text)


def _curves(plt, ppo: dict, rows: dict, name: str) -> None:
    """Training reward and makespan per episode, with the baselines' test means."""
    curve = np.asarray(ppo["curve"], dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    window = max(1, len(curve) // 50)
    for ax, column, label in ((axes[0], 1, "episode return"), (axes[1], 2, "makespan (steps)")):
        ax.plot(curve[:, 0], curve[:, column], color="0.8", linewidth=0.5)
        smooth = np.convolve(curve[:, column], np.ones(window) / window, mode="valid")
        ax.plot(curve[window - 1:, 0], smooth, color="C0", label=f"MaskablePPO ({window}-episode mean)")
        ax.set_xlabel("timesteps")
        ax.set_ylabel(label)
    for baseline, color in (("random", "C3"), ("greedy", "C1"), ("ect", "C2"), ("cpsat", "C4")):
        axes[1].axhline(np.mean(rows[baseline]), color=color, linestyle="--", label=f"{baseline} (test mean)")
    axes[1].legend(fontsize=7)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"MaskablePPO on the paper's scenario: {name} ({ppo.get('reward', 'makespan')} reward)")
    fig.tight_layout()
    fig.savefig(IMG / f"rl-{name}.png", dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train")
    p.add_argument("--config", choices=list(CONFIGS), required=True)
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--steps", type=int, default=2_000_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reward", choices=list(REWARDS), default="makespan")
    p = sub.add_parser("baselines")
    p.add_argument("--time-limit", type=float, default=5.0)
    p.add_argument("--config", choices=["no-distances", "distances"], action="append")
    sub.add_parser("report")
    p = sub.add_parser("all")
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--time-limit", type=float, default=5.0)
    args = parser.parse_args()
    if args.command == "train":
        train(args.config, args.minutes, args.steps, args.seed, args.reward)
    elif args.command == "baselines":
        baselines(args.time_limit, args.config or ("no-distances", "distances"))
    elif args.command == "report":
        report()
    else:
        baselines(args.time_limit)
        for config in ("no-distances", "distances"):
            train(config, args.minutes, 2_000_000)
        report()


if __name__ == "__main__":
    main()
