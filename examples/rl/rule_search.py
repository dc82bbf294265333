"""A learned dispatching rule: ECT's planning loop with a learned priority, found by the cross-entropy method.

``LearnedRule(weights)`` plans the visible jobs exactly as ECT does (``spdl.scheduling.rules.ECTRule``:
repeatedly the (job, option) of the best key, travel included, busy robots counted free at
their projected end; commit the first planned job whose robots are idle, else wait) but
its key is a learned linear function of per-option features instead of the completion
time alone::

    key(j, o) = completion + w . (duration, travel, delay, waited, regret, centre, nearest, slot)

* ``completion`` — planned start + duration, in ticks from now (ECT's key; weight 1);
* ``duration``  — the option's processing time; ``travel`` — its robots' travel to the job;
* ``delay``     — planned start - now (waiting for a busy robot included);
* ``waited``    — how long the job has been in the visible queue;
* ``regret``    — the job's second-best planned completion minus its best (the classic
  regret heuristic: serve first the job that loses most if its best robot goes elsewhere);
* ``centre``    — the job's distance to the grid's centre;
* ``nearest``   — distance from the job to the nearest other visible job;
* ``slot``      — its position in the queue;
* ``idle``      — 1 when every robot of the option is idle now (assigning now reveals the next job);
* ``specialist`` — 1 when the option is the fastest for the job;
* ``travel2``   — travel squared / 20.

With ``w = 0`` it *is* ECT (a test checks the schedules are the same). It acts through the
env like every baseline (event queries, the 3-job window, robots committed when idle,
no future job known), so it is an online policy. The weights are fitted by CEM
(population 16, elite 4) on training projects (the env's samples, seeds >= 1000, fresh
ones every generation), starting from ECT; they are stored in a small JSON file that
``train.py evaluate`` reads.

    python examples/rl/rule_search.py --seed 0 --generations 20
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from spdl.gym.policies import Policy, _fallback  # noqa: E402

FEATURES = ("duration", "travel", "delay", "waited", "regret", "centre", "nearest", "slot", "idle", "specialist",
            "travel2")
ROOT = Path(__file__).resolve().parents[2]
RUNS = ROOT / "examples" / "rl" / "results" / "runs"


class LearnedRule(Policy):
    """ECT's planning loop with a learned linear key (module docstring)."""

    name = "learned-rule"

    def __init__(self, weights):
        self.w = [float(v) for v in weights]
        assert len(self.w) <= len(FEATURES)
        self.w += [0.0] * (len(FEATURES) - len(self.w))  # a rule fitted on fewer features: the rest are 0

    def __call__(self, env) -> int:
        env = env.unwrapped
        sim = env.sim
        mask = env._mask
        K = env.options_per_slot
        now = sim.now
        w = self.w
        visible = list(sim.visible)
        slot = {j: s for s, j in enumerate(visible)}
        free = [(max(sim.proj_free[r], now + 1) if sim.free_at[r] > now else now) for r in range(sim.n_robots)]
        loc = list(sim.loc)
        centre = env._obs.low + 0.5 * (1.0 / np.where(env._obs.inv_extent > 0, env._obs.inv_extent, 1.0))
        centre_id = sim.coords_id(tuple(float(v) for v in centre))
        static = {}
        for j in visible:
            start = sim.jobs[j].start
            others = [sim.distance(start, sim.jobs[i].start) for i in visible if i != j]
            t0 = sim.t0[j]
            static[j] = (now - (t0 if t0 is not None else now), sim.distance(start, centre_id),
                         min(others) if others else 0.0, slot[j])
        claimed = 0
        remaining = list(visible)
        while remaining:
            cands = []
            for j in remaining:
                options = sim.jobs[j].options
                comps = []
                for k in range(min(K, len(options))):
                    o = options[k]
                    if not sim.allowed(j, o):
                        continue
                    st = sim.projected_start(j, o, free, loc)
                    travel = max((sim.travel(r, loc[r], sim.jobs[j].start) for r in o.robots), default=0)
                    comps.append((st + o.duration - now, k, o, st, travel))
                if not comps:
                    continue
                ordered = sorted(c[0] for c in comps)
                fastest = min(c[2].duration for c in comps)
                regret = (ordered[1] - ordered[0]) if len(ordered) > 1 else 0.0
                waited, centre_d, nearest, s = static[j]
                for comp, k, o, st, travel in comps:
                    idle = 1.0 if all(free[r] <= now for r in o.robots) else 0.0
                    key = comp + w[0] * o.duration + w[1] * travel + w[2] * (st - now) + w[3] * waited + \
                        w[4] * regret + w[5] * centre_d + w[6] * nearest + w[7] * s + w[8] * idle + \
                        w[9] * (o.duration == fastest) + w[10] * travel * travel / 20.0
                    cands.append((key, comp, o.duration, j, k, o, st))
            if not cands:
                break
            _, _, _, j, k, o, st = min(cands, key=lambda c: c[:5])
            if not (o.bits & claimed) and mask[slot[j] * K + k]:
                return slot[j] * K + k
            end_loc = sim.jobs[j].end
            for r in o.robots:
                free[r] = st + o.duration
                if end_loc != sim.loc_none:
                    loc[r] = end_loc
                claimed |= 1 << r
            remaining = [i for i in remaining if i != j]
        if mask[env.wait_action]:
            return env.wait_action
        return _fallback(env)


def episodes(env, weights, options_list) -> list[float]:
    from spdl.gym.simulate import run_episode

    policy = LearnedRule(weights)
    return [run_episode(env, policy, seed=0, options=o).makespan for o in options_list]


def search(seed: int, generations: int, population: int = 16, elite: int = 4, projects: int = 16,
           n_features: int = len(FEATURES)) -> dict:
    from train import paper_model

    from spdl.gym import AssemblyEnv

    env = AssemblyEnv(paper_model(), query="event", travel=True, distances=True)
    rng = np.random.default_rng(seed)
    mean = np.zeros(n_features)
    std = np.full(n_features, 0.5)
    history = []
    started = time.perf_counter()
    for g in range(generations):
        options = [{"project_seed": int(s)} for s in rng.integers(1000, 2**31 - 1, size=projects)]
        candidates = [mean.copy()] + [mean + std * rng.standard_normal(n_features) for _ in range(population - 1)]
        scores = [float(np.mean(episodes(env, c, options))) for c in candidates]
        order = np.argsort(scores)
        elites = np.asarray([candidates[i] for i in order[:elite]])
        mean = elites.mean(axis=0)
        std = np.maximum(elites.std(axis=0), 0.02) * 0.9 + 0.1 * std
        ect = float(np.mean(episodes(env, np.zeros(n_features), options)))
        history.append({"generation": g, "best": scores[order[0]], "mean_candidate": scores[0], "ect": ect,
                        "seconds": round(time.perf_counter() - started, 1)})
        print(f"gen {g}: best {scores[order[0]]:.1f}, current mean {scores[0]:.1f}, ect {ect:.1f} on these "
              f"projects; w = {np.round(mean, 3).tolist()}", flush=True)
    # the final weights: the mean, checked against the best seen on a fresh validation set
    val = [{"project_seed": int(s)} for s in rng.integers(1000, 2**31 - 1, size=64)]
    final = float(np.mean(episodes(env, mean, val)))
    ect = float(np.mean(episodes(env, np.zeros(n_features), val)))
    print(f"validation (64 training-distribution projects): learned {final:.1f}, ect {ect:.1f}")
    return {"weights": mean.tolist(), "features": list(FEATURES[:n_features]), "history": history, "validation": final,
            "validation_ect": ect, "seconds": round(time.perf_counter() - started, 1),
            "generations": generations, "population": population, "elite": elite, "projects_per_generation": projects}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--projects", type=int, default=16)
    parser.add_argument("--features", type=int, default=len(FEATURES), help="the first N features")
    args = parser.parse_args()
    from train import TEST, paper_model, test_project

    from spdl.gym import AssemblyEnv

    data = search(args.seed, args.generations, args.population, projects=args.projects, n_features=args.features)
    env = AssemblyEnv(paper_model(), query="event", travel=True, distances=True)
    test = episodes(env, data["weights"], [{"project": test_project(s, True)} for s in TEST])
    name = f"rule-dist-event-cem-f{args.features}-s{args.seed}"
    meta = {"name": name, "spec": {"algo": "rule", "distances": True, "query": "event", "reward": None,
                                   "state": "rule"}, "seed": args.seed, **data, "test_projects": TEST,
            "test_makespans": test}
    RUNS.mkdir(parents=True, exist_ok=True)
    (RUNS / f"{name}.json").write_text(json.dumps(meta, separators=(",", ":")))
    print(f"{name}: test mean {np.mean(test):.2f}")


if __name__ == "__main__":
    main()
