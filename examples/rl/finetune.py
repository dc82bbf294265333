"""Fine-tune the distilled scorer (``distill.py``) on the makespan itself: antithetic evolution strategies
with common random numbers.

Imitation is bounded by what the linear student can copy of the rollout planner; this optimises the
student's own makespan instead. From the weights ``w`` of a committed distilled run, each iteration draws
``--pairs`` directions ``eps`` and ``--batch`` fresh training projects (the env's samples, seeds >= 1000
from a seeded RNG; never the test projects), plays ``w + sigma eps`` and ``w - sigma eps`` on the SAME
projects (common random numbers: the pair's difference has none of the projects' own spread, which is
about 12 ticks per project) and steps along ``sum_i (f(w - sigma eps_i) - f(w + sigma eps_i)) eps_i``,
normalised by the std of the candidates' means (ARS, Mania et al. 2018) and through Adam. The scorer
takes the argmax of ``w . phi``, so only ``w``'s direction matters: ``w`` is rescaled to its starting
norm after every step, which keeps ``sigma`` meaningful. Every ``--val-every`` iterations ``w`` is
played on ``--validation`` fixed validation projects (another seeded stream, apart from the training
seeds), compared paired with the starting weights on the same projects; the weights kept are the best
on validation, the start if nothing beats it. ``--method reinforce`` instead samples ``--pairs`` episodes per
project from the softmax of the scores at temperature ``--tau`` and steps along REINFORCE's gradient, the greedy
scorer's makespan on the same project as the baseline (docs/experiments.md has both runs: neither beat its start
beyond the noise).

Episodes run on ``FastSim`` (``rollout.py``) built with the project's TRUE jobs (``true_sim``): the
scorer's features only look at the visible window (``distill.features`` truncates the queue to it), so
this is the env's episode, about twice as fast, and the features of a state are cached across the
candidates of an iteration (they share the state until their choices differ). A test checks that the
makespans equal the env's (``spdl.gym.simulate.run_episode``).

    python examples/rl/finetune.py --start examples/rl/results/runs/distilled-dist-event-rollout-n128-h1-s0.json \\
        --seed 0 --iterations 40 --pairs 8 --batch 24 --validation 200 --workers 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from distill import FEATURES, RUNS, evaluate_scorer, features  # noqa: E402
from rollout import FastSim, _cell, ect_action  # noqa: E402


def true_sim(env, project_seed: int) -> FastSim:
    """The env's project ``project_seed`` at its first decision as a FastSim holding ALL its jobs, the unseen
    ones in arrival order (for playing whole episodes; a policy on it must look only at the visible window)."""
    env.reset(seed=0, options={"project_seed": int(project_seed)})
    root = FastSim.from_env(env)
    sim = env.unwrapped.sim
    lay = root.lay
    visible = set(sim.visible)
    table = sim.locations
    for j, spec in enumerate(sim.jobs):
        if j in visible or sim.assigned[j] is not None:
            continue
        root.queue.append(([(o.robots[0], o.duration) for o in spec.options[: lay.K]],
                           _cell(table[spec.start], lay.cell), None))
    return root


def _key(sim: FastSim) -> tuple:
    """What ``features`` reads of a state: the clock, the robots, the visible jobs (content, not identity)."""
    return (sim.now, tuple(sim.free), tuple(sim.loc),
            tuple((tuple(o), c, t) for o, c, t in sim.queue[: sim.lay.visible]))


def play(start: FastSim, w: np.ndarray, cache: dict | None = None) -> int:
    """The scorer ``w`` (``distill.ScorerPolicy``'s argmax over the valid actions) from ``start`` to the end:
    the makespan. ``cache``: state key -> (actions, features), shared by the weights played on one project."""
    sim = start.copy()
    sim.settle()
    while sim.queue:
        acts = sim.actions()
        if len(acts) > 1:
            key = _key(sim) if cache is not None else None
            phi = cache.get(key) if cache is not None else None
            if phi is None:
                phi = features(sim, acts, ect_action(sim))
                if cache is not None:
                    cache[key] = phi
            a = acts[int(np.argmax(phi @ w))]
        else:
            a = acts[0]
        sim.apply(a)
    return sim.end


_ENV = None


def _project(args: tuple) -> list[int]:
    """One project, every candidate weight vector on it (a worker's task; the env is built once per process)."""
    global _ENV
    from rollout import _env

    if _ENV is None:
        _ENV = _env()
    seed, cands = args
    start = true_sim(_ENV, seed)
    cache: dict = {}
    return [play(start, np.asarray(c, dtype=float), cache) for c in cands]


def makespans(seeds: list[int], cands: list[np.ndarray], pool=None) -> np.ndarray:
    """(candidates, projects): each candidate's makespan on each project."""
    tasks = [(s, [list(map(float, c)) for c in cands]) for s in seeds]
    rows = list(pool.map(_project, tasks, chunksize=1)) if pool is not None else [_project(t) for t in tasks]
    return np.asarray(rows, dtype=float).T


def _sampled(args: tuple) -> tuple[int, list[tuple[int, list[float]]]]:
    """One project for REINFORCE (a worker's task): the greedy scorer's makespan (the baseline) and ``k``
    episodes of the softmax policy ``exp(w . phi / tau)``, each with its makespan and score function."""
    global _ENV
    from rollout import _env

    if _ENV is None:
        _ENV = _env()
    seed, w, k, tau, sample_seed = args
    w = np.asarray(w, dtype=float)
    start = true_sim(_ENV, seed)
    cache: dict = {}
    greedy = play(start, w, cache)
    rng = np.random.default_rng(sample_seed)
    out = []
    for _ in range(k):
        sim = start.copy()
        sim.settle()
        grad = np.zeros(len(w))
        while sim.queue:
            acts = sim.actions()
            if len(acts) > 1:
                key = _key(sim)
                phi = cache.get(key)
                if phi is None:
                    phi = cache[key] = features(sim, acts, ect_action(sim))
                z = phi @ w / tau
                p = np.exp(z - z.max())
                p /= p.sum()
                i = int(rng.choice(len(acts), p=p))
                grad += (phi[i] - p @ phi) / tau
                a = acts[i]
            else:
                a = acts[0]
            sim.apply(a)
        out.append((sim.end, grad.tolist()))
    return greedy, out


def reinforce_step(w: np.ndarray, rng: np.random.Generator, samples: int, batch: int, tau: float, pool=None
                   ) -> tuple[np.ndarray, dict]:
    """REINFORCE on the softmax scorer, the greedy scorer's makespan on the same project as the baseline:
    the gradient of the sampled policy's mean makespan (a pilot against ``es_step``)."""
    seeds = [int(s) for s in rng.integers(1000, 2**31 - 1, size=batch)]
    tasks = [(s, list(map(float, w)), samples, tau, int(rng.integers(2**31))) for s in seeds]
    rows = list(pool.map(_sampled, tasks, chunksize=1)) if pool is not None else [_sampled(t) for t in tasks]
    g = np.zeros(len(w))
    sampled, greedy = [], []
    for base, eps in rows:
        greedy.append(base)
        for m, sf in eps:
            g += (m - base) * np.asarray(sf)
            sampled.append(m)
    g /= len(sampled)
    return g, {"plus": sampled, "minus": greedy, "seeds": seeds}


class Adam:
    """Adam on a minimisation gradient (why: the ES estimates' scale varies between iterations)."""

    def __init__(self, n: int, lr: float, b1: float = 0.9, b2: float = 0.999):
        self.lr, self.b1, self.b2 = lr, b1, b2
        self.m, self.v, self.t = np.zeros(n), np.zeros(n), 0

    def step(self, g: np.ndarray) -> np.ndarray:
        self.t += 1
        self.m = self.b1 * self.m + (1 - self.b1) * g
        self.v = self.b2 * self.v + (1 - self.b2) * g * g
        mh, vh = self.m / (1 - self.b1 ** self.t), self.v / (1 - self.b2 ** self.t)
        return -self.lr * mh / (np.sqrt(vh) + 1e-8)


def es_step(w: np.ndarray, rng: np.random.Generator, pairs: int, batch: int, sigma: float, pool=None
            ) -> tuple[np.ndarray, dict]:
    """One antithetic ES estimate with common random numbers: the (ascent-free) descent direction on the
    mean makespan over ``batch`` fresh training projects, and what was measured."""
    seeds = [int(s) for s in rng.integers(1000, 2**31 - 1, size=batch)]
    eps = rng.standard_normal((pairs, len(w)))
    cands = [w + sigma * e for e in eps] + [w - sigma * e for e in eps]
    ms = makespans(seeds, cands, pool).mean(axis=1)
    plus, minus = ms[:pairs], ms[pairs:]
    scale = float(np.std(ms)) or 1.0
    g = ((plus - minus)[:, None] * eps).sum(axis=0) / (pairs * scale)
    return g, {"plus": plus.tolist(), "minus": minus.tolist(), "seeds": seeds}


def run(start: np.ndarray, seed: int, iterations: int, pairs: int, batch: int, sigma: float, lr: float,
        validation: int, val_every: int, workers: int = 1, log=print, method: str = "es", tau: float = 0.5) -> dict:
    """The fine-tuning loop (module docstring); returns the kept weights and the history."""
    from concurrent.futures import ProcessPoolExecutor

    started = time.perf_counter()
    rng = np.random.default_rng([30_000, seed])  # training projects and directions
    val_rng = np.random.default_rng([40_000, seed])  # the validation projects, a separate stream
    val_seeds = [int(s) for s in val_rng.integers(1000, 2**31 - 1, size=validation)]
    norm = float(np.linalg.norm(start))
    w = start.copy()
    opt = Adam(len(w), lr)
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        base = makespans(val_seeds, [start], pool)[0]
        best = {"iteration": -1, "validation": float(base.mean()), "weights": start.tolist()}
        history = [{"iteration": -1, "validation": float(base.mean()), "paired_diff": 0.0, "paired_se": 0.0,
                    "seconds": round(time.perf_counter() - started, 1)}]
        log(f"start: validation {base.mean():.2f} on {validation} projects")
        for it in range(iterations):
            if method == "es":
                g, info = es_step(w, rng, pairs, batch, sigma, pool)
            else:  # pairs: sampled episodes per project
                g, info = reinforce_step(w, rng, pairs, batch, tau, pool)
            w = w + opt.step(g)
            w *= norm / np.linalg.norm(w)
            row = {"iteration": it, "pairs_mean": float(np.mean(info["plus"] + info["minus"])),
                   "grad_norm": float(np.linalg.norm(g)), "seconds": round(time.perf_counter() - started, 1)}
            if (it + 1) % val_every == 0 or it == iterations - 1:
                v = makespans(val_seeds, [w], pool)[0]
                d = v - base
                row.update({"validation": float(v.mean()), "paired_diff": float(d.mean()),
                            "paired_se": float(d.std(ddof=1) / np.sqrt(len(d))), "weights": w.tolist()})
                if v.mean() < best["validation"]:
                    best = {"iteration": it, "validation": float(v.mean()), "weights": w.tolist()}
            history.append(row)
            log(f"it {it}: batch mean {row['pairs_mean']:.2f}"
                + (f", validation {row['validation']:.2f} (paired {row['paired_diff']:+.2f} ± {row['paired_se']:.2f})"
                   if "validation" in row else "") + f" [{row['seconds']:.0f} s]")
    finally:
        if pool is not None:
            pool.shutdown()
    return {"weights": best["weights"], "kept_iteration": best["iteration"], "validation": best["validation"],
            "validation_start": float(base.mean()), "history": history,
            "seconds": round(time.perf_counter() - started, 1),
            "budget": {"method": method, "iterations": iterations, "pairs": pairs, "batch": batch, "sigma": sigma,
                       "tau": tau, "lr": lr, "validation_projects": validation, "val_every": val_every,
                       "workers": workers,
                       "episodes": iterations * (2 * pairs if method == "es" else pairs + 1) * batch
                       + validation * (1 + -(-iterations // val_every))}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", type=Path, required=True, help="a distilled run's JSON (its weights)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=40)
    parser.add_argument("--pairs", type=int, default=8, help="antithetic directions per iteration")
    parser.add_argument("--batch", type=int, default=24, help="training projects per iteration (shared by all)")
    parser.add_argument("--sigma", type=float, default=0.2)
    parser.add_argument("--lr", type=float, default=0.05)
    parser.add_argument("--validation", type=int, default=200)
    parser.add_argument("--val-every", type=int, default=5)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--method", choices=("es", "reinforce"), default="es",
                        help="reinforce: a pilot (softmax scorer, --pairs samples per project, --tau)")
    parser.add_argument("--tau", type=float, default=0.5)
    parser.add_argument("--no-test", action="store_true", help="a pilot: no test evaluation, no run file")
    args = parser.parse_args()
    from train import TEST

    src = json.loads(args.start.read_text())
    assert tuple(src["features"]) == FEATURES, "the 18 base features"
    data = run(np.asarray(src["weights"], dtype=float), args.seed, args.iterations, args.pairs, args.batch,
               args.sigma, args.lr, args.validation, args.val_every, args.workers, method=args.method, tau=args.tau)
    print(f"kept iteration {data['kept_iteration']}: validation {data['validation']:.2f} "
          f"(start {data['validation_start']:.2f}), {data['seconds'] / 60:.1f} min", flush=True)
    if args.no_test:
        return
    test = evaluate_scorer(data["weights"], TEST, FEATURES)
    name = f"finetuned-{args.method}-{src['name'].removeprefix('distilled-').rsplit('-s', 1)[0]}-s{args.seed}"
    meta = {"name": name, "spec": {**src["spec"], "algo": "finetuned", "method": args.method}, "seed": args.seed,
            "features": list(FEATURES), "start": {"run": src["name"], "weights": src["weights"]},
            "teacher": src.get("teacher"), **data, "test_projects": TEST, "test_makespans": test}
    RUNS.mkdir(parents=True, exist_ok=True)
    (RUNS / f"{name}.json").write_text(json.dumps(meta, separators=(",", ":")))
    print(f"{name}: test mean {np.mean(test):.2f} (start {np.mean(src['test_makespans']):.2f})")


if __name__ == "__main__":
    main()
