"""A learned dispatching policy distilled from the rollout planner (``rollout.py``): a linear scorer over actions.

``ScorerPolicy(weights)`` scores every valid action of a decision — each assignment of a
visible job to an idle robot, and ``wait`` — by a linear function ``w . phi(s, a)`` of
hand-made features of the action in the current state, and takes the highest
(a conditional-logit / "pointer" policy: the same weights for every candidate, so it
is invariant to the order of the visible jobs and the robots). The features use only
what the env shows an online policy (the visible queue, the robots' positions and
projected free times, how long each job has waited); none looks at a future job:

* ``wait``, ``next_event`` (ticks to the next robot becoming free, wait only);
* ``end`` (ticks from now to the job's end), ``travel``, ``duration``, ``specialist``
  (1 when the robot is the job's fastest), ``slot``, ``waited``, ``idle_left`` (idle
  robots left after the action), ``centre`` (job to grid centre), ``nearest`` (job to
  the nearest other visible job);
* ``plan_mean``, ``plan_max``, ``plan_min``: after the action, ECT's plan of the visible
  jobs only (deterministic: the queue as seen, no sampled job), the mean / latest /
  earliest robot free time, ticks from now;
* ``is_ect``: 1 for ECT's own choice;
* ``next_ect``, ``cover``, ``next_work``: for one unseen job drawn from the declared
  distribution, after that plan: the expected completion under ECT, the robots' mean
  expected distance to it, the expected work it adds (exact expectations over the grid).

``--features extended`` adds a deterministic two-job lookahead (``LOOKAHEAD``; the first
unseen job on a 4 x 4 quadrature of the grid, the second on a 10 x 10 one, each assigned
by ECT after the plan): ``near`` (expected distance to the nearest robot), ``spread``
(std of the robots' free times), ``two_end``, ``two_work`` (the second job's expected
completion and added work), ``two_sum`` (the expected mean robot free time after both),
``two_near`` (``near`` after the first). Tried: no better than the 18 (docs/experiments.md).

The weights are fitted on the teacher's decisions — ``RolloutPolicy`` (``--samples``
sampled futures, ``--horizon`` unseen jobs per rollout, ECT base) on training projects (the env's samples, seeds >= 1000)
— by softmax cross-entropy with L2 (``--l2``) over the valid actions of each decision,
in ``--iterations`` rounds of DAgger: round 0 labels the teacher's own trajectories;
each later round runs the current student on fresh training projects and labels the
states it visits with the teacher's choice, then refits on everything. The weights kept
are those of the round with the best mean makespan on ``--validation`` further training
projects (never the test projects). ``--cem-generations`` then searches the weights by CEM
on the makespan itself, kept only if better on the validation projects (tried once: it was
not). The result is a JSON file (weights, feature names, the rounds, test makespans) that
``train.py evaluate`` reads. The seed picks the training and validation projects and the
teacher's sampled futures.

    python examples/rl/distill.py --seed 0 --iterations 3 --projects 50 --validation 48
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rollout import FastSim, RolloutPolicy, ect_action  # noqa: E402

from spdl.gym.policies import Policy, _fallback  # noqa: E402

FEATURES = ("wait", "next_event", "end", "travel", "duration", "specialist", "slot", "waited", "idle_left", "centre",
            "nearest", "plan_mean", "plan_max", "plan_min", "is_ect", "next_ect", "cover", "next_work")
#: the two-job lookahead features (``--features extended``, module docstring)
LOOKAHEAD = ("near", "spread", "two_end", "two_work", "two_sum", "two_near")
EXTENDED = FEATURES + LOOKAHEAD
ROOT = Path(__file__).resolve().parents[2]
RUNS = ROOT / "examples" / "rl" / "results" / "runs"
#: feature scale (ticks and cells / SCALE) so that the weights are of order 1
SCALE = 10.0


def _plan(sim: FastSim) -> tuple[list[int], list[tuple[int, int]]]:
    """ECT's plan of the visible jobs from ``sim`` (a copy is played; no future jobs): robots' free times, cells."""
    sim = sim.copy()
    sim.queue = sim.queue[: sim.lay.visible]
    sim.run(ect_action)
    return sim.free, sim.loc


class _Grid:
    """The declared distribution of an unseen job, on the grid: every cell, every template, their weights."""

    def __init__(self, lay):
        xs, ys = np.meshgrid(np.arange(lay.width), np.arange(lay.height), indexing="ij")
        self.x, self.y = xs.ravel().astype(float), ys.ravel().astype(float)
        self.lay = lay
        # dur[t][r]: template t's duration on robot r (inf if it cannot)
        self.dur = np.full((len(lay.templates), lay.n_robots), np.inf)
        for t, opts in enumerate(lay.templates):
            for r, d in opts:
                self.dur[t, r] = d
        self.weights = lay.weights

    def expectations(self, free: list[int], loc: list[tuple[int, int]], now: int) -> tuple[float, float]:
        """For one unseen job: E[ECT's completion of it] (ticks from now), the robots' mean E[distance to it],
        E[the work it adds to the robot ECT gives it] (its end minus when that robot is free)."""
        lay = self.lay
        dist = np.stack([np.abs(self.x - loc[r][0]) + np.abs(self.y - loc[r][1]) for r in range(lay.n_robots)])
        travel = np.stack([np.ceil(dist[r] / lay.speed[r] - 1e-9) if lay.travel_on and lay.speed[r] else 0 * dist[r]
                           for r in range(lay.n_robots)])
        depart = np.asarray([max(f, now + 1) if f > now else now for f in free], dtype=float)[:, None]
        base = depart + travel
        best = work = 0.0
        for t, w in enumerate(self.weights):
            end = base + self.dur[t][:, None]
            r = np.argmin(end, axis=0)
            cols = np.arange(end.shape[1])
            best += w * float(end[r, cols].mean())
            work += w * float((end[r, cols] - depart[r, 0]).mean())
        return best - now, float(dist.mean()), work


class _Quad:
    """Two unseen jobs from the declared distribution, deterministically: the first on a ``q`` x ``q`` quadrature of
    the grid (block centres) x every template, the second on a ``q2`` x ``q2`` one; exact template weights.
    Vectorised over the first job's outcomes so that a two-job expectation costs a few array operations."""

    def __init__(self, lay, q: int = 4, q2: int = 10):
        def centres(n: int, size: int) -> np.ndarray:
            step = size / n
            return np.floor(np.arange(n) * step + step / 2)

        qx, qy = np.meshgrid(centres(q, lay.width), centres(q, lay.height), indexing="ij")
        self.qx, self.qy = qx.ravel(), qy.ravel()
        x2, y2 = np.meshgrid(centres(q2, lay.width), centres(q2, lay.height), indexing="ij")
        self.x2, self.y2 = x2.ravel(), y2.ravel()
        self.dur = np.full((len(lay.templates), lay.n_robots), np.inf)
        for t, opts in enumerate(lay.templates):
            for r, d in opts:
                self.dur[t, r] = d
        self.w = np.asarray(lay.weights, dtype=float)
        self.speed = np.array([s if (s and lay.travel_on) else np.inf for s in lay.speed])

    def travel(self, lx: np.ndarray, ly: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        """Robots at (lx, ly) (B, R) to cells (cx, cy) (C,): ticks (B, R, C), rounded up as the env does."""
        d = np.abs(cx[None, None, :] - lx[:, :, None]) + np.abs(cy[None, None, :] - ly[:, :, None])
        return np.ceil(d / self.speed[None, :, None] - 1e-9)

    def step(self, depart: np.ndarray, lx: np.ndarray, ly: np.ndarray, cx: np.ndarray, cy: np.ndarray):
        """ECT's choice for one job at each cell and of each template: its end (B, T, C) and robot (B, T, C)."""
        end = (depart[:, :, None] + self.travel(lx, ly, cx, cy))[:, None, :, :] + self.dur[None, :, :, None]
        r = np.argmin(end, axis=2)
        return np.take_along_axis(end, r[:, :, None, :], axis=2)[:, :, 0, :], r

    def lookahead(self, free: list[int], loc: list[tuple[int, int]], now: int) -> tuple[float, ...]:
        """From robots free at ``free`` at cells ``loc``: LOOKAHEAD's values (ticks / cells from now)."""
        R = len(free)
        depart = np.array([[max(f, now + 1) if f > now else now for f in free]], dtype=float)
        lx = np.array([[c[0] for c in loc]], dtype=float)
        ly = np.array([[c[1] for c in loc]], dtype=float)
        near = float(self.travel(lx, ly, self.x2, self.y2)[0].min(axis=0).mean())
        spread = float(np.std(np.asarray(free, dtype=float) - now))
        e1, r1 = self.step(depart, lx, ly, self.qx, self.qy)  # the first unseen job: (1, T, Q)
        T, Q = e1.shape[1], e1.shape[2]
        B = T * Q
        idx = np.arange(B)
        rr, ee = r1[0].ravel(), e1[0].ravel()
        dep2, lx2, ly2 = np.repeat(depart, B, axis=0), np.repeat(lx, B, axis=0), np.repeat(ly, B, axis=0)
        dep2[idx, rr] = np.maximum(ee, now + 1)
        lx2[idx, rr], ly2[idx, rr] = np.tile(self.qx, T), np.tile(self.qy, T)
        wq = np.repeat(self.w, Q) / Q
        e2, r2 = self.step(dep2, lx2, ly2, self.x2, self.y2)  # the second, after each first: (B, T, C)
        dep_r2 = np.take_along_axis(np.repeat(dep2[:, None, :], T, axis=1), r2, axis=2)
        end2 = e2.mean(axis=2) @ self.w
        work2 = (e2 - dep_r2).mean(axis=2) @ self.w
        mean1 = (dep2.sum(axis=1) - R * now) / R
        near2 = self.travel(lx2, ly2, self.x2, self.y2).min(axis=1).mean(axis=1)
        return (near, spread, float(wq @ end2) - now, float(wq @ work2), float(wq @ (mean1 + work2 / R)),
                float(wq @ near2))


def features(root: FastSim, actions: list[tuple[int, int] | None], ect: tuple[int, int] | None,
             names: tuple[str, ...] = FEATURES) -> np.ndarray:
    """``phi(s, a)`` for each action (rows), ``names`` (columns: FEATURES, or EXTENDED)."""
    lay = root.lay
    now = root.now
    grid = getattr(lay, "_grid", None)
    if grid is None:
        grid = lay._grid = _Grid(lay)
    q = root.queue[: lay.visible]
    centre = ((lay.width - 1) / 2.0, (lay.height - 1) / 2.0)
    idle = sum(1 for f in root.free if f <= now)
    extended = len(names) > len(FEATURES)
    assert tuple(names) == (EXTENDED if extended else FEATURES), names
    if extended:
        quad = getattr(lay, "_quad", None)
        if quad is None:
            quad = lay._quad = _Quad(lay)
    out = np.zeros((len(actions), len(names)))
    for i, a in enumerate(actions):
        row = out[i]
        sim = root.copy()
        if a is None:
            row[0] = 1.0
            busy = [f for f in root.free if f > now]
            row[1] = (min(busy) - now) / SCALE if busy else 0.0
            row[8] = idle
        else:
            s, k = a
            opts, cell, t0 = q[s]
            r, dur = opts[k]
            travel = lay.travel(r, root.loc[r], cell)
            row[2] = (travel + dur) / SCALE
            row[3] = travel / SCALE
            row[4] = dur / SCALE
            row[5] = 1.0 if dur == min(d for _, d in opts) else 0.0
            row[6] = s
            row[7] = (now - (t0 if t0 is not None else now)) / SCALE
            row[8] = idle - 1
            row[9] = (abs(cell[0] - centre[0]) + abs(cell[1] - centre[1])) / SCALE
            others = [abs(cell[0] - c[0]) + abs(cell[1] - c[1]) for j, (_, c, _) in enumerate(q) if j != s]
            row[10] = min(others) / SCALE if others else 0.0
        sim.queue = sim.queue[: lay.visible]
        sim.apply(a)
        free, loc = _plan(sim)
        free = [max(f, now) - now for f in free]
        row[11], row[12], row[13] = sum(free) / len(free) / SCALE, max(free) / SCALE, min(free) / SCALE
        row[14] = 1.0 if a == ect else 0.0
        nxt, cover, work = grid.expectations([now + f for f in free], loc, now)
        row[15], row[16], row[17] = nxt / SCALE, cover / SCALE, work / SCALE
        if extended:
            row[len(FEATURES):] = np.asarray(quad.lookahead([now + f for f in free], loc, now)) / SCALE
    return out


def decision(env, names: tuple[str, ...] = FEATURES) -> tuple[list[int], np.ndarray]:
    """The valid actions (env encoding) of the env's current decision and their features."""
    env = env.unwrapped
    K = env.options_per_slot
    valid = [int(a) for a in np.flatnonzero(env._mask)]
    root = FastSim.from_env(env)
    acts = [None if a == env.wait_action else divmod(a, K) for a in valid]
    return valid, features(root, acts, ect_action(root), names)


class ScorerPolicy(Policy):
    """The distilled linear scorer (module docstring)."""

    name = "distilled"

    def __init__(self, weights, names: tuple[str, ...] | list[str] = FEATURES):
        self.w = np.asarray(weights, dtype=float)
        self.names = tuple(names)
        assert len(self.w) == len(self.names)

    def __call__(self, env) -> int:
        env = env.unwrapped
        valid, phi = decision(env, self.names)
        if not valid:
            return _fallback(env)
        return valid[int(np.argmax(phi @ self.w))]


def fit(data: list[tuple], l2: float, iters: int = 300, temperature: float | None = None) -> np.ndarray:
    """Softmax cross-entropy over each decision's actions, L2 on the weights (L-BFGS). The target: the
    teacher's choice, or (``temperature`` in ticks) the softmax of minus its rollout scores."""
    from scipy.optimize import minimize

    n_f = data[0][0].shape[1]
    kept = [d for d in data if len(d[0]) > 1]
    phis = [d[0] for d in kept]
    sizes = np.array([len(p) for p in phis])
    X = np.concatenate(phis)
    seg = np.repeat(np.arange(len(phis)), sizes)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    if temperature is None:
        Q = np.zeros(len(X))
        Q[starts + np.asarray([d[1] for d in kept])] = 1.0
    else:
        q = np.concatenate([-(d[2] - d[2].min()) / temperature for d in kept])
        e = np.exp(q)
        Q = e / np.add.reduceat(e, starts)[seg]
    XQ = X.T @ Q

    def loss(w):
        z = X @ w
        zmax = np.maximum.reduceat(z, starts)
        e = np.exp(z - zmax[seg])
        den = np.add.reduceat(e, starts)
        lse = np.log(den) + zmax
        f = float(np.sum(lse) - Q @ z) / len(phis) + l2 * float(w @ w)
        p = e / den[seg]
        g = (X.T @ p - XQ) / len(phis) + 2 * l2 * w
        return f, g

    res = minimize(loss, np.zeros(n_f), jac=True, method="L-BFGS-B", options={"maxiter": iters})
    return res.x


def label(env, policy: Policy, teacher: RolloutPolicy, project_seed: int, beta: float, rng,
          names: tuple[str, ...] = FEATURES) -> tuple[list, float]:
    """One training project: ``policy`` acts (the teacher with probability ``beta`` per decision), every
    state is labelled with the teacher's choice. The decisions and the episode's makespan."""
    env.reset(seed=0, options={"project_seed": project_seed})
    out = []
    while True:
        valid, phi = decision(env, names)
        t = teacher(env)
        if len(valid) > 1:
            scores = dict(teacher.last_scores)
            out.append((phi, valid.index(t), np.asarray([scores[a] for a in valid])))
        a = t if beta >= 1 or (beta > 0 and rng.random() < beta) else policy(env)
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return out, float(info["makespan"])


def _episode(args: tuple) -> tuple[list, float]:
    """One labelled project in a worker process: the teacher acts (``weights`` None, round 0) or the student
    with ``weights`` (DAgger); the teacher labels every state (``label`` with beta 1 or 0)."""
    from rollout import _env

    samples, seed, horizon, project_seed, names, weights = args
    teacher = RolloutPolicy(samples, seed, horizon=horizon, score="sum")
    student = teacher if weights is None else ScorerPolicy(weights, names)
    return label(_env(), student, teacher, project_seed, 1.0 if weights is None else 0.0, None, names)


def run(seed: int, iterations: int, projects: int, l2: float, samples: int, horizon: int, val: int,
        cem_generations: int = 0, cem_population: int = 16, cem_elite: int = 4, cem_projects: int = 32,
        cem_std: float = 0.3, names: tuple[str, ...] = FEATURES, workers: int = 1) -> dict:
    from rollout import _env

    from spdl.gym.simulate import run_episode

    env = _env()
    rng = np.random.default_rng(20_000 + seed)
    teacher = RolloutPolicy(samples, seed, horizon=horizon, score="sum")
    data: list = []
    history = []
    w = np.zeros(len(names))
    w[names.index("is_ect")] = 1.0  # before round 0 fits: ECT (only used with beta < 1)
    started = time.perf_counter()
    val_seeds = [int(s) for s in rng.integers(1000, 2**31 - 1, size=val)]
    for it in range(iterations):
        seeds = [int(s) for s in rng.integers(1000, 2**31 - 1, size=projects)]
        student = ScorerPolicy(w, names)
        beta = 1.0 if it == 0 else 0.0
        if workers > 1:  # independent projects (beta is 0 or 1: no random draw per decision)
            from concurrent.futures import ProcessPoolExecutor

            acting = None if beta >= 1 else list(map(float, w))
            with ProcessPoolExecutor(workers) as pool:
                done = list(pool.map(_episode, [(samples, seed, horizon, s, names, acting) for s in seeds]))
        else:
            done = [label(env, student, teacher, s, beta, rng, names) for s in seeds]
        makespans = []
        for d, m in done:
            data.extend(d)
            makespans.append(m)
        w = fit(data, l2)
        v = float(np.mean([run_episode(env, ScorerPolicy(w, names), seed=0, options={"project_seed": s}).makespan
                           for s in val_seeds]))
        history.append({"iteration": it, "decisions": len(data), "acting_mean": float(np.mean(makespans)),
                        "validation": v, "weights": w.tolist(), "seconds": round(time.perf_counter() - started, 1)})
        print(f"round {it}: {len(data)} decisions, {'teacher' if beta else 'student'} acting {np.mean(makespans):.1f}, "
              f"student on {val} validation projects {v:.1f}; w = {np.round(w, 2).tolist()}", flush=True)
    best = min(history, key=lambda h: h["validation"])
    cem_history = []
    if cem_generations:
        w = np.asarray(best["weights"])
        mean, std = w.copy(), np.full(len(w), cem_std)
        for g in range(cem_generations):
            seeds = [{"project_seed": int(s)} for s in rng.integers(1000, 2**31 - 1, size=cem_projects)]
            cands = [mean.copy()] + [mean + std * rng.standard_normal(len(w)) for _ in range(cem_population - 1)]
            scores = [float(np.mean([run_episode(env, ScorerPolicy(c, names), seed=0, options=o).makespan
                                     for o in seeds]))
                      for c in cands]
            order = np.argsort(scores)
            elites = np.asarray([cands[i] for i in order[:cem_elite]])
            mean = elites.mean(axis=0)
            std = np.maximum(elites.std(axis=0), 0.02) * 0.9 + 0.1 * std
            cem_history.append({"generation": g, "best": scores[order[0]], "mean_candidate": scores[0],
                                "seconds": round(time.perf_counter() - started, 1)})
            print(f"cem {g}: best {scores[order[0]]:.1f}, current mean {scores[0]:.1f}", flush=True)
        v = float(np.mean([run_episode(env, ScorerPolicy(mean, names), seed=0, options={"project_seed": s}).makespan
                           for s in val_seeds]))
        print(f"cem: the mean on the validation projects {v:.1f} (distilled: {best['validation']:.1f})")
        cem_history.append({"validation": v, "weights": mean.tolist()})
        if v < best["validation"]:
            best = {"iteration": "cem", "validation": v, "weights": mean.tolist()}
    from spdl.gym import ECTPolicy

    ect_val = float(np.mean([run_episode(env, ECTPolicy(), seed=0, options={"project_seed": s}).makespan
                             for s in val_seeds]))
    print(f"validation: ect {ect_val:.1f}; the round of the best validation: {best['iteration']} ({best['validation']:.1f})")
    return {"weights": best["weights"], "features": list(names), "history": history, "validation": best["validation"],
            "validation_ect": ect_val, "round": best["iteration"], "seconds": round(time.perf_counter() - started, 1),
            "iterations": iterations, "projects_per_round": projects, "l2": l2, "validation_projects": val,
            "cem": {"generations": cem_generations, "population": cem_population, "elite": cem_elite,
                    "projects": cem_projects, "std": cem_std, "history": cem_history},
            "teacher": {"samples": samples, "horizon": horizon, "score": "sum", "base": "ect", "seed": seed}}


def evaluate_scorer(weights, projects: list[int], names: tuple[str, ...] | list[str] = FEATURES) -> list[float]:
    """The scorer on the test projects (``train.py evaluate`` calls this with the run's feature names)."""
    from rollout import _env
    from train import test_project

    from spdl.gym.simulate import run_episode

    env = _env()
    policy = ScorerPolicy(weights, names)
    return [run_episode(env, policy, seed=0, options={"project": test_project(s, True)}).makespan for s in projects]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--projects", type=int, default=40, help="training projects per round")
    parser.add_argument("--l2", type=float, default=1e-3)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--horizon", type=int, default=3)
    parser.add_argument("--validation", type=int, default=32, help="training-distribution projects to pick the round")
    parser.add_argument("--cem-generations", type=int, default=0, help="then CEM on the makespan from the fit")
    parser.add_argument("--cem-population", type=int, default=16)
    parser.add_argument("--cem-projects", type=int, default=32)
    parser.add_argument("--cem-std", type=float, default=0.3)
    parser.add_argument("--features", choices=("base", "extended"), default="base",
                        help="FEATURES, or EXTENDED (with the two-job lookahead)")
    parser.add_argument("--workers", type=int, default=1, help="processes labelling the teacher's trajectories")
    args = parser.parse_args()
    from train import TEST

    names = EXTENDED if args.features == "extended" else FEATURES
    data = run(args.seed, args.iterations, args.projects, args.l2, args.samples, args.horizon, args.validation,
               args.cem_generations, args.cem_population, 4, args.cem_projects, args.cem_std, names, args.workers)
    test = evaluate_scorer(data["weights"], TEST, names)
    tag = "" if args.features == "base" else f"x{len(names)}-"
    if args.iterations > 1:
        tag += f"dagger{args.iterations}x{args.projects}-"
    default = not tag and (args.samples, args.horizon) == (64, 3)  # the first committed runs' names
    name = (f"distilled-dist-event-rollout-s{args.seed}" if default else
            f"distilled-{tag}dist-event-rollout-n{args.samples}-h{args.horizon}-s{args.seed}")
    meta = {"name": name, "spec": {"algo": "distilled", "distances": True, "query": "event", "reward": None,
                                   "state": "scorer"}, "seed": args.seed, **data, "test_projects": TEST,
            "test_makespans": test}
    RUNS.mkdir(parents=True, exist_ok=True)
    (RUNS / f"{name}.json").write_text(json.dumps(meta, separators=(",", ":")))
    print(f"{name}: test mean {np.mean(test):.2f} ({data['seconds'] / 60:.1f} min)")


if __name__ == "__main__":
    main()
