"""The paper's RL experiment on spdl's Gymnasium backend: paper-faithful runs, an ablation, baselines.

examples/paper_rl.spd: 50-job projects, 3 visible, Table 2 times, robots travelling
on a 20 x 20 grid (``--distances``) or not (``--no-distances``). An agent is trained
on projects the env samples (seeds >= 1000) and evaluated on the 100 test
projects of ``projects.py`` (a version-independent generator). docs/experiments.md
has the setup, the tables and the commands that made them.

    python examples/rl/train.py baselines [--cpsat-offline 3] [--cpsat-window 0.5]
    python examples/rl/train.py train --algo ppo --query step --reward expanded --seed 0 --steps 200000
    python examples/rl/train.py evaluate examples/rl/results/runs/NAME.zip --projects 0..99
    python examples/rl/train.py bench-vec            # steps/s: 1 env vs 2 subprocess workers
    python examples/rl/train.py report               # the tables of docs/experiments.md, the curves
    python examples/rl/train.py deciding --minutes 120   # the deciding runs (2M steps each), from their checkpoints

A run with ``--checkpoint-every N`` saves itself every N steps (``NAME.ckpt.zip``/``.ckpt.json``, each written to
a temporary and renamed) and goes on from there when started again with the same arguments, so runs longer than
a sitting finish over several.

``--algo``: ``ppo`` and ``a2c`` (discrete actions, no mask), ``maskppo`` (MaskablePPO:
the mask), ``ddpg``, ``sac``, ``td3`` (continuous scores through
:class:`spdl.gym.wrappers.ContinuousActions`, argmax over every action: no mask).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from projects import make_project, parse_range  # noqa: E402

from spdl.gym.wrappers import SampledProjects, paper_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper_rl.spd"
RESULTS = ROOT / "examples" / "rl" / "results"
RUNS = RESULTS / "runs"
IMG = ROOT / "docs" / "img"
DOC = ROOT / "docs" / "experiments.md"
TEST = list(range(100))
DISCRETE = ("ppo", "maskppo", "a2c")
CONTINUOUS = ("ddpg", "sac", "td3")
ALGOS = DISCRETE + CONTINUOUS
#: an evaluation episode that has not finished after this many steps counts as unfinished
EVAL_MAX_STEPS = 1500

_MODEL = None


def paper_model():
    global _MODEL
    if _MODEL is None:
        import spdl

        _MODEL = spdl.load(PAPER)
    return _MODEL


def env_spec(algo: str, distances: bool, query: str, reward: str, state: str) -> dict:
    return {"algo": algo, "distances": distances, "query": query, "reward": reward, "state": state}


def run_name(spec: dict, seed: int) -> str:
    return (f"{spec['algo']}-{'dist' if spec['distances'] else 'nodist'}-{spec['query']}-{spec['reward']}"
            f"{'' if spec['state'] == 'paper' else '-' + spec['state']}-s{seed}")


def build_env(spec: dict, max_steps: int | None = 1500):
    return paper_env(paper_model(), distances=spec["distances"], reward=spec["reward"], query=spec["query"],
                     state=spec["state"], continuous=spec["algo"] in CONTINUOUS, valid_only=False,
                     max_steps=max_steps, projections=spec.get("projections", False))


def _training_env(spec: dict, seed: int):
    import torch

    torch.set_num_threads(1)
    return SampledProjects(build_env(spec), seed)


def _learner(algo: str, venv, seed: int):
    from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3

    common = dict(seed=seed, verbose=0, device="cpu", gamma=0.99)
    net = dict(net_arch=[64, 64])
    n_envs = venv.num_envs
    if algo in ("ppo", "maskppo"):
        kwargs = dict(n_steps=2048 // n_envs, batch_size=256, n_epochs=5, learning_rate=3e-4, ent_coef=0.01,
                      policy_kwargs=net, **common)
        if algo == "maskppo":
            from sb3_contrib import MaskablePPO

            return MaskablePPO("MlpPolicy", venv, **kwargs)
        return PPO("MlpPolicy", venv, **kwargs)
    if algo == "a2c":
        return A2C("MlpPolicy", venv, ent_coef=0.01, policy_kwargs=net, **common)
    off = dict(buffer_size=100_000, learning_starts=1000, batch_size=256, policy_kwargs=net, **common)
    return {"ddpg": DDPG, "sac": SAC, "td3": TD3}[algo]("MlpPolicy", venv, **off)


def load_learner(path: Path, algo: str, env=None):
    """A saved learner; with ``env``, ready to train on (a checkpoint resumed)."""
    from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3

    if algo == "maskppo":
        from sb3_contrib import MaskablePPO

        return MaskablePPO.load(path, env=env, device="cpu")
    return {"ppo": PPO, "a2c": A2C, "ddpg": DDPG, "sac": SAC, "td3": TD3}[algo].load(path, env=env, device="cpu")


def make_venv(spec: dict, seed: int, envs: int, vec: str):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [partial(_training_env, spec, seed * 1000 + i) for i in range(envs)]
    if vec == "subproc" and envs > 1:
        return SubprocVecEnv(fns, start_method="fork")
    return DummyVecEnv(fns)


def train(spec: dict, steps: int, seed: int, envs: int = 2, vec: str = "subproc", minutes: float = 1e9,
          out: Path = RUNS, evaluate_on: list[int] = TEST, checkpoint_every: int = 0, probe: list[int] | None = None) -> dict:
    """Train to ``steps`` env steps, then save the model and its JSON (curve, test makespans).

    ``checkpoint_every`` (steps, 0: never): a run that outlasts a sitting. Every so many steps the model and
    what the run has gathered go to ``NAME.ckpt.zip``/``NAME.ckpt.json`` beside the result (each written to a
    temporary, then renamed), with the deterministic policy's makespans on the ``probe`` projects (a learning
    curve on held-out projects); a later call with the same arguments goes on from there. A run stopped by
    ``minutes`` leaves its checkpoint and no result. Resuming keeps the learner's weights, optimiser and step
    count; the env's project sampler restarts from its seed, so a resumed run is not the uninterrupted one."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    name = run_name(spec, seed)
    ckpt_zip, ckpt_json = out / f"{name}.ckpt.zip", out / f"{name}.ckpt.json"
    venv = make_venv(spec, seed, envs, vec)
    past: dict = {"curve": [], "seconds": 0.0, "probes": []}
    if checkpoint_every and ckpt_zip.exists() and ckpt_json.exists():
        model = load_learner(ckpt_zip, spec["algo"], env=venv)
        past = json.loads(ckpt_json.read_text())
        print(f"{name}: resuming at {model.num_timesteps} steps", flush=True)
    else:
        model = _learner(spec["algo"], venv, seed)
    probe = probe or []

    def checkpoint(curve: list, seconds: float, probing: bool = True) -> None:
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / f"{name}.ckpt.tmp.zip"
        model.save(tmp)
        os.replace(tmp, ckpt_zip)
        probes = past["probes"]
        if probing and probe and (not probes or probes[-1]["timesteps"] < model.num_timesteps):
            probes.append({"timesteps": int(model.num_timesteps), "makespans": evaluate_model(model, spec, probe)})
        data = {"name": name, "spec": spec, "seed": seed, "timesteps": int(model.num_timesteps),
                "seconds": round(seconds, 1), "curve": curve, "probe_projects": probe, "probes": probes}
        _write_atomic(ckpt_json, json.dumps(data, separators=(",", ":")))

    class Curves(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows: list = list(past["curve"])
            self.returns = np.zeros(envs)
            self.started = time.perf_counter()
            self.next_checkpoint = (model.num_timesteps // checkpoint_every + 1) * checkpoint_every if checkpoint_every else 0

        def elapsed(self) -> float:
            return past["seconds"] + time.perf_counter() - self.started

        def _on_step(self) -> bool:
            self.returns += np.asarray(self.locals["rewards"], dtype=float)
            for i, done in enumerate(self.locals["dones"]):
                if done:
                    info = self.locals["infos"][i]
                    self.rows.append((self.num_timesteps, round(float(self.returns[i]), 4),
                                      float(info.get("makespan", np.nan))))
                    self.returns[i] = 0.0
            if checkpoint_every and self.num_timesteps >= self.next_checkpoint:
                self.next_checkpoint += checkpoint_every
                checkpoint(self.rows, self.elapsed())
            return time.perf_counter() - self.started < minutes * 60

    curves = Curves()
    left = max(0, steps - model.num_timesteps)
    if left:
        model.learn(total_timesteps=left, callback=curves, reset_num_timesteps=model.num_timesteps == 0)
    seconds = curves.elapsed()
    venv.close()
    if model.num_timesteps < steps:  # stopped by the clock: the checkpoint is where the next sitting starts
        if checkpoint_every:
            checkpoint(curves.rows, seconds, probing=False)
        print(f"{name}: stopped at {model.num_timesteps} of {steps} steps after {seconds:.0f} s", flush=True)
        return {"name": name, "timesteps": int(model.num_timesteps), "finished": False}
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / f"{name}.zip")
    t = time.perf_counter()
    makespans = evaluate_model(model, spec, evaluate_on)
    data = {"name": name, "spec": spec, "seed": seed, "timesteps": int(model.num_timesteps), "seconds": round(seconds, 1),
            "steps_per_second": round(model.num_timesteps / seconds, 1), "envs": envs, "vec": vec,
            "episodes": len(curves.rows), "curve": curves.rows, "test_projects": evaluate_on,
            "test_makespans": makespans, "eval_seconds": round(time.perf_counter() - t, 1),
            "torch": torch.__version__}
    if past["probes"] or probe:
        data["probe_projects"], data["probes"] = probe, past["probes"]
    _write_atomic(out / f"{name}.json", json.dumps(data, separators=(",", ":")))
    for done in (ckpt_zip, ckpt_json):  # the result holds all the checkpoint did
        done.unlink(missing_ok=True)
    finished = [m for m in makespans if m is not None]
    print(f"{name}: {model.num_timesteps} steps in {seconds:.0f} s ({model.num_timesteps / seconds:.0f}/s), "
          f"test mean {np.mean(finished) if finished else float('nan'):.1f} ({len(finished)}/{len(makespans)} finished)",
          flush=True)
    return data


def _write_atomic(path: Path, text: str) -> None:
    """``text`` to ``path`` by way of a temporary beside it, so an interrupted write leaves the old file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


_PROJECTS: dict[tuple[int, bool], object] = {}


def test_project(seed: int, travel: bool):
    key = (seed, travel)
    if key not in _PROJECTS:
        _PROJECTS[key] = make_project(paper_model(), seed, travel)
    return _PROJECTS[key]


def evaluate_model(model, spec: dict, projects: list[int]) -> list[float | None]:
    """Deterministic actions on each test project; ``None`` for an episode unfinished after EVAL_MAX_STEPS."""
    env = build_env(spec, max_steps=EVAL_MAX_STEPS)
    masked = spec["algo"] == "maskppo"
    out: list[float | None] = []
    for s in projects:
        obs, _ = env.reset(seed=0, options={"project": test_project(s, spec["distances"])})
        while True:
            if masked:
                action, _ = model.predict(obs, action_masks=env.unwrapped.action_masks(), deterministic=True)
            else:
                action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action if spec["algo"] in CONTINUOUS else int(action))
            if terminated or truncated:
                break
        out.append(float(info["makespan"]) if terminated else None)
    return out


def evaluate_rule(weights, projects: list[int]) -> list[float | None]:
    """A learned rule (rule_search.py) on the test projects: the harness of the baselines (event queries)."""
    from rule_search import LearnedRule

    from spdl.gym import AssemblyEnv
    from spdl.gym.simulate import run_episode

    env = AssemblyEnv(paper_model(), query="event", travel=True, distances=True)
    policy = LearnedRule(weights)
    return [run_episode(env, policy, seed=0, options={"project": test_project(s, True)}).makespan for s in projects]


def evaluate(path: Path, projects: list[int]) -> list[float | None]:
    """Re-run a committed result: a ``.zip`` (an SB3 model, its settings in the ``.json`` beside it) or the
    ``.json`` of a learned rule; prints the mean and whether it equals the stored makespans."""
    meta = json.loads(path.with_suffix(".json").read_text())
    spec = meta["spec"]
    if spec["algo"] == "rule":
        makespans = evaluate_rule(meta["weights"], projects)
    elif spec["algo"] in ("distilled", "finetuned"):  # a linear scorer: distilled, or fine-tuned by finetune.py
        from distill import evaluate_scorer

        makespans = evaluate_scorer(meta["weights"], projects, meta["features"])
    elif spec["algo"] == "rollout":
        from rollout import evaluate as evaluate_rollout
        from rollout import make_rollout

        makespans = evaluate_rollout(make_rollout(spec, meta["seed"]), projects, verbose=False)
    else:
        model = load_learner(path.with_suffix(".zip"), spec["algo"])
        makespans = evaluate_model(model, spec, projects)
    stored = dict(zip(meta["test_projects"], meta["test_makespans"], strict=True))
    same = all(stored.get(s, "missing") == m for s, m in zip(projects, makespans, strict=True))
    finished = [m for m in makespans if m is not None]
    print(f"{meta['name']}: mean makespan {np.mean(finished) if finished else float('nan'):.2f} on {len(finished)}/"
          f"{len(projects)} projects finished; {'matches' if same else 'DIFFERS FROM'} the stored results")
    return makespans


# ---------------------------------------------------------------------------------------------- baselines
def baselines(distances: bool, cpsat_offline: float, cpsat_window: float, projects: list[int] = TEST) -> dict:
    """Every baseline of baselines.py on the test projects (event queries: the same schedules as step queries)."""
    from baselines import WindowCPSAT

    from spdl.gym import AssemblyEnv, ECTPolicy, GreedyPolicy, RandomPolicy, ReplayPolicy
    from spdl.gym.simulate import finish_episode, run_episode
    from spdl.scheduling.dispatch import dispatch

    model = paper_model()
    env = AssemblyEnv(model, query="event", travel=distances, distances=distances)
    full = AssemblyEnv(model, query="event", travel=distances, distances=distances, visible=50)
    rows: dict[str, list] = {}
    seconds: dict[str, float] = {}

    def timed(name, fn):
        t = time.perf_counter()
        rows[name] = [fn(s) for s in projects]
        seconds[name] = round(time.perf_counter() - t, 1)
        print(f"  {'dist' if distances else 'nodist'} {name}: {np.mean(rows[name]):.2f} ({seconds[name]:.0f} s)", flush=True)

    def online(policy, e=env):
        return lambda s: run_episode(e, policy, seed=0, options={"project": test_project(s, distances)}).makespan

    timed("random", online(RandomPolicy(0)))
    timed("greedy", online(GreedyPolicy()))
    timed("ect", online(ECTPolicy()))
    timed("ect-dispatch", lambda s: dispatch(test_project(s, distances), "ect", window=3).makespan)
    timed("ect-early", lambda s: dispatch(test_project(s, distances), "ect", window=3, commit="early").makespan)
    timed("ect-full", online(ECTPolicy(), full))
    if cpsat_window > 0:
        window = WindowCPSAT(time_limit=cpsat_window)
        timed("cpsat-window", online(window))
        rows["cpsat-window_not_optimal"] = [window.not_optimal, window.solves]
    if cpsat_offline > 0:
        from spdl import cpsat
        from spdl.diagnostics import SpdlError

        bounds, status = [], []

        def offline(s):
            project = test_project(s, distances)
            try:
                schedule = cpsat.solve(project, cpsat.Options(time_limit=cpsat_offline, workers=1, seed=0))
                status.append(schedule.status)
                bounds.append(schedule.lower_bound)
            except SpdlError:
                schedule = dispatch(project, "ect")
                status.append("no solution (offline ECT)")
                bounds.append(None)
            full.reset(seed=0, options={"project": project})
            policy = ReplayPolicy(schedule)
            policy.reset(full)
            return finish_episode(full, policy).makespan

        timed("cpsat-offline", offline)
        rows["cpsat-offline_lower_bound"], rows["cpsat-offline_status"] = bounds, status
    data = {"distances": distances, "projects": projects, "cpsat_offline_limit": cpsat_offline,
            "cpsat_window_limit": cpsat_window, "seconds": seconds, "results": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"baselines-{'dist' if distances else 'nodist'}.json").write_text(json.dumps(data, separators=(",", ":")))
    return data


# ---------------------------------------------------------------------------------------------- vector envs
def bench_vec(steps: int) -> dict:
    """Env steps/s of PPO training: one env in-process vs 2 subprocess workers (SB3's SubprocVecEnv), and raw
    stepping with gymnasium's AsyncVectorEnv vs SyncVectorEnv (random actions)."""
    import gymnasium

    out = {}
    spec = env_spec("ppo", True, "step", "expanded", "paper")
    for envs, vec in ((1, "dummy"), (2, "dummy"), (2, "subproc")):
        tmp = RESULTS / "bench"
        data = train(spec, steps, 0, envs, vec, out=tmp, evaluate_on=[])
        out[f"ppo {envs} env(s), {vec}"] = data["steps_per_second"]
    for cls in (gymnasium.vector.SyncVectorEnv, gymnasium.vector.AsyncVectorEnv):
        venv = cls([partial(build_env, spec) for _ in range(2)])
        venv.reset(seed=0)
        venv.action_space.seed(0)
        t = time.perf_counter()
        for _ in range(steps // 2):
            venv.step(venv.action_space.sample())
        out[f"random actions, gymnasium {cls.__name__} x2"] = round(steps / (time.perf_counter() - t), 1)
        venv.close()
    print(json.dumps(out, indent=1))
    (RESULTS / "bench-vec.json").write_text(json.dumps(out, indent=1))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train")
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--query", choices=("step", "event"), default="step")
    p.add_argument("--reward", choices=("expanded", "base", "makespan"), default="expanded")
    p.add_argument("--state", choices=("paper", "full"), default="paper")
    p.add_argument("--no-distances", dest="distances", action="store_false")
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--minutes", type=float, default=1e9, help="a wall-clock cap as well")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--envs", type=int, default=2)
    p.add_argument("--vec", choices=("subproc", "dummy"), default="subproc")
    p.add_argument("--projects", default="0..99", help="test projects to evaluate on afterwards")
    p.add_argument("--out", type=Path, default=RUNS, help="where the run goes (the longer runs: results/long)")
    p.add_argument("--checkpoint-every", type=int, default=0,
                   help="steps between checkpoints (0: none); a run with one goes on from it when started again")
    p.add_argument("--probe", default="", help="projects to evaluate at each checkpoint (a held-out curve)")
    p = sub.add_parser("deciding", help="the deciding runs, one after another, each going on from its checkpoint")
    p.add_argument("--steps", type=int, default=DECIDING_STEPS)
    p.add_argument("--minutes", type=float, default=60.0, help="this sitting's wall-clock budget for all of them")
    p.add_argument("--only", help="a comma-separated subset of the runs' names")
    p = sub.add_parser("evaluate")
    p.add_argument("model", type=Path)
    p.add_argument("--projects", default="0..99")
    p = sub.add_parser("baselines")
    p.add_argument("--cpsat-offline", type=float, default=3.0, help="seconds per project (0: skip)")
    p.add_argument("--cpsat-window", type=float, default=0.5, help="seconds per decision (0: skip)")
    p.add_argument("--projects", default="0..99")
    p.add_argument("--only", choices=("dist", "nodist"))
    p = sub.add_parser("bench-vec")
    p.add_argument("--steps", type=int, default=20_000)
    sub.add_parser("report")
    p = sub.add_parser("all", help="everything of docs/experiments.md, one run after another (hours)")
    p.add_argument("--steps", type=int, default=50_000)
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.command == "train":
        spec = env_spec(args.algo, args.distances, args.query, args.reward, args.state)
        train(spec, args.steps, args.seed, args.envs, args.vec, args.minutes, out=args.out,
              evaluate_on=parse_range(args.projects), checkpoint_every=args.checkpoint_every,
              probe=parse_range(args.probe) if args.probe else None)
    elif args.command == "deciding":
        deciding(args.steps, args.minutes, args.only.split(",") if args.only else None)
    elif args.command == "evaluate":
        evaluate(args.model, parse_range(args.projects))
    elif args.command == "baselines":
        for distances in (True, False):
            if args.only and args.only != ("dist" if distances else "nodist"):
                continue
            baselines(distances, args.cpsat_offline, args.cpsat_window, parse_range(args.projects))
    elif args.command == "bench-vec":
        bench_vec(args.steps)
    elif args.command == "all":
        run_all(args.steps)
    else:
        from report import report

        report()


#: the deciding runs' budget per run, their checkpoints' spacing and the test projects each checkpoint is probed
#: on (a held-out learning curve; the finished run is evaluated on all of TEST)
DECIDING_STEPS = 2_000_000
DECIDING_EVERY = 100_000
DECIDING_PROBE = TEST[:30]
DECIDING = RESULTS / "deciding"


def deciding_runs() -> list[tuple[dict, int]]:
    """The paper's configuration (PPO, every time step, eq. 6, the paper's state, no mask): first the control
    without distances, then with them, 5 seeds each; A2C after them, 3 seeds each."""
    runs = [(env_spec("ppo", distances, "step", "expanded", "paper"), seed) for distances in (False, True)
            for seed in range(5)]
    return runs + [(env_spec("a2c", distances, "step", "expanded", "paper"), seed) for distances in (False, True)
                   for seed in range(3)]


def deciding(steps: int, minutes: float, only: list[str] | None = None) -> None:
    """The deciding runs in order within ``minutes`` of wall time: a finished run is skipped, an unfinished one
    goes on from its checkpoint (one env process: the machine's other core stays free)."""
    started = time.perf_counter()
    for spec, seed in deciding_runs():
        name = run_name(spec, seed)
        if (only and name not in only) or (DECIDING / f"{name}.json").exists():
            continue
        left = minutes - (time.perf_counter() - started) / 60
        if left <= 1:
            break
        train(spec, steps, seed, envs=2, vec="dummy", minutes=left, out=DECIDING, evaluate_on=TEST,
              checkpoint_every=DECIDING_EVERY, probe=DECIDING_PROBE)


def run_all(steps: int) -> None:
    """The runs of docs/experiments.md in sequence: baselines, the paper's configuration, the ablation
    (3 seeds), the state comparison, the learned rule (3 seeds) and its clone, the rollout planner and the
    scorer distilled from it (3 seeds each), the report."""
    import subprocess

    for distances in (True, False):
        baselines(distances, 2.0, 0.5)
    for algo, n in (("a2c", steps), ("ddpg", 20_000), ("td3", 20_000), ("sac", 15_000)):
        train(env_spec(algo, True, "step", "expanded", "paper"), n, 0)
    train(env_spec("ppo", True, "step", "base", "paper"), steps, 0)
    train(env_spec("ppo", False, "step", "expanded", "paper"), steps, 0)
    for seed in range(3):
        for algo in ("ppo", "maskppo"):
            for query in ("step", "event"):
                for reward in ("expanded", "makespan"):
                    train(env_spec(algo, True, query, reward, "paper"), steps, seed)
    train(env_spec("maskppo", True, "event", "makespan", "full"), steps, 0)
    here = Path(__file__).resolve().parent
    for seed in range(3):
        subprocess.run([sys.executable, str(here / "rule_search.py"), "--seed", str(seed), "--generations", "30",
                        "--projects", "24"], check=True)
    teacher = min(RUNS.glob("rule-dist-event-cem-f11-s*.json"), key=lambda p: json.loads(p.read_text())["validation"])
    subprocess.run([sys.executable, str(here / "imitate.py"), "--teacher", str(teacher), "--seed", "0"], check=True)
    for seed in range(3):
        subprocess.run([sys.executable, str(here / "rollout.py"), "evaluate", "--samples", "64", "--horizon", "3",
                        "--score", "sum", "--seed", str(seed), "--out", str(RUNS / f"rollout-ect-n64-h3-s{seed}.json")],
                       check=True)
        subprocess.run([sys.executable, str(here / "distill.py"), "--seed", str(seed), "--iterations", "1",
                        "--projects", "40", "--validation", "24"], check=True)
    from report import report

    report()


if __name__ == "__main__":
    main()
