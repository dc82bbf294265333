"""The pilots behind distill.py's settings: teacher labels recorded once, students fitted and compared on
validation projects (training-distribution projects, never the test projects).

``label`` plays a teacher (``RolloutPolicy``, ``--samples``/``--horizon``) on training projects and
records, per decision, the state (a ``FastSim``'s fields), the valid actions, the teacher's choice and
its rollout scores; the features are recomputed from the states, so one labelling serves every feature
set. ``fit`` fits a linear scorer on one or more label files (``--features``, ``--l2``, ``--is-ect-offset``:
added to the fitted ``is_ect`` weight, ``--deviation-weight``: decisions where the teacher leaves ECT's
choice counted that many times) and prints its mean makespan on ``--validation`` projects against ECT's
(paired difference, 95 % interval over projects). docs/experiments.md lists what was run.

    python examples/rl/distill_pilots.py label --samples 128 --horizon 1 --projects 710000..710039 --out h1.pkl
    python examples/rl/distill_pilots.py fit h1.pkl --features base --validation 150
    python examples/rl/distill_pilots.py soups --validation 150

``soups`` plays, on the same validation projects, the committed students' weights (each scaled to unit norm),
their averages ("weight soups": per seed over the five configurations, per configuration over the seeds, all
fifteen) and the hand-set scorer ``-(plan_mean + next_work / 3)``: the horizon-1 teacher's score with the
sampled job replaced by the exact expectation over the declared distribution (ties to ECT's choice).
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import distill  # noqa: E402
from rollout import FastSim, Layout, RolloutPolicy, _env, ect_action  # noqa: E402

#: the validation projects of the pilots (env samples; disjoint from the test projects by construction)
VALIDATION = 800_000


def _label_one(args: tuple[int, int, int]) -> tuple[int, float, float, list]:
    """One project: the teacher acts; per decision with a choice, (state, actions, choice, scores)."""
    from spdl.gym import ECTPolicy
    from spdl.gym.simulate import run_episode

    samples, horizon, seed = args
    env = _env()
    teacher = RolloutPolicy(samples, 0, horizon=horizon, score="sum")
    env.reset(seed=0, options={"project_seed": seed})
    K = env.unwrapped.options_per_slot
    records = []
    while True:
        e = env.unwrapped
        valid = [int(a) for a in np.flatnonzero(e._mask)]
        root = FastSim.from_env(e)
        a = teacher(env)
        if len(valid) > 1:
            scores = dict(teacher.last_scores)
            records.append(((root.now, list(root.free), list(root.loc), list(root.queue), root.end),
                            [None if v == e.wait_action else divmod(v, K) for v in valid], valid.index(a),
                            [scores[v] for v in valid]))
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    ect = run_episode(env, ECTPolicy(), seed=0, options={"project_seed": seed}).makespan
    return seed, float(info["makespan"]), float(ect), records


def dataset(paths: list[Path], names: tuple[str, ...]) -> list[tuple]:
    """The recorded decisions of ``paths`` as ``distill.fit`` wants them, features ``names``."""
    lay = Layout(_env())
    out = []
    for path in paths:
        for _, _, _, records in pickle.loads(path.read_bytes()):
            for (now, free, loc, queue, end), acts, choice, scores in records:
                root = FastSim(lay, now, list(free), list(loc), list(queue), end)
                out.append((distill.features(root, acts, ect_action(root), names), choice, np.asarray(scores)))
    return out


#: the committed students that `soups` averages: (configuration, run name with ``{}`` for the seed)
STUDENTS = (("h3", "distilled-dist-event-rollout-s{}"), ("h1", "distilled-dist-event-rollout-n128-h1-s{}"),
            ("dagger", "distilled-dagger3x40-dist-event-rollout-n128-h1-s{}"),
            ("es", "finetuned-es-dist-event-rollout-n128-h1-s{}"),
            ("reinforce", "finetuned-reinforce-dist-event-rollout-n128-h1-s{}"))


def soups(validation: int, workers: int) -> None:
    """The ``soups`` pilot (module docstring): each candidate's mean on the validation projects, paired with ECT."""
    import json
    from multiprocessing import Pool

    import finetune

    unit = {}
    for config, run in STUDENTS:
        for seed in range(3):
            w = np.asarray(json.loads((distill.RUNS / f"{run.format(seed)}.json").read_text())["weights"], dtype=float)
            unit[(config, seed)] = w / np.linalg.norm(w)
    col = {n: i for i, n in enumerate(distill.FEATURES)}

    def hand(**weights: float) -> np.ndarray:
        w = np.zeros(len(distill.FEATURES))
        for name, value in weights.items():
            w[col[name]] = value
        return w

    cands = {"ect": hand(is_ect=1.0), "expected h1 score": hand(plan_mean=-1.0, next_work=-1 / 3, is_ect=1e-3)}
    cands.update({f"{config} s{seed}": w for (config, seed), w in unit.items()})
    for seed in range(3):
        cands[f"soup: seed {seed}, 5 configurations"] = np.mean([unit[(c, seed)] for c, _ in STUDENTS], axis=0)
    for config, _ in STUDENTS:
        cands[f"soup: {config}, 3 seeds"] = np.mean([unit[(config, k)] for k in range(3)], axis=0)
    cands["soup: all 15"] = np.mean(list(unit.values()), axis=0)
    seeds = list(range(VALIDATION, VALIDATION + validation))
    with Pool(workers) as pool:
        m = finetune.makespans(seeds, list(cands.values()), pool)
    for name, row in zip(cands, m, strict=True):
        d = row - m[0]
        print(f"{name:34s} {row.mean():7.2f}  vs ect {d.mean():+6.2f} +- {1.96 * d.std(ddof=1) / np.sqrt(len(d)):.2f}")


def main() -> None:
    from concurrent.futures import ProcessPoolExecutor

    from projects import parse_range

    from spdl.gym import ECTPolicy
    from spdl.gym.simulate import run_episode

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("label")
    a.add_argument("--samples", type=int, default=64)
    a.add_argument("--horizon", type=int, default=3)
    a.add_argument("--projects", default="710000..710039", help="training project seeds (>= 1000)")
    a.add_argument("--workers", type=int, default=2)
    a.add_argument("--out", type=Path, required=True)
    f = sub.add_parser("fit")
    f.add_argument("labels", type=Path, nargs="+")
    f.add_argument("--features", choices=("base", "extended"), default="base")
    f.add_argument("--l2", type=float, default=1e-3)
    f.add_argument("--is-ect-offset", type=float, default=0.0)
    f.add_argument("--deviation-weight", type=int, default=1)
    f.add_argument("--validation", type=int, default=150)
    so = sub.add_parser("soups")
    so.add_argument("--validation", type=int, default=150)
    so.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if args.cmd == "soups":
        soups(args.validation, args.workers)
        return
    if args.cmd == "label":
        seeds = parse_range(args.projects)
        assert min(seeds) >= 1000, "training projects only"
        with ProcessPoolExecutor(args.workers) as pool:
            done = list(pool.map(_label_one, [(args.samples, args.horizon, s) for s in seeds]))
        args.out.write_bytes(pickle.dumps(done))
        d = np.array([m - e for _, m, e, _ in done])
        print(f"teacher n{args.samples} h{args.horizon}: {np.mean([m for _, m, _, _ in done]):.2f}, ect "
              f"{np.mean([e for _, _, e, _ in done]):.2f} (diff {d.mean():+.2f} +- {1.96 * d.std() / np.sqrt(len(d)):.2f})")
        return
    names = distill.EXTENDED if args.features == "extended" else distill.FEATURES
    data = dataset(args.labels, names)
    col = names.index("is_ect")
    data = [d for d in data for _ in range(args.deviation_weight if d[0][d[1], col] < 0.5 else 1)]
    w = distill.fit(data, args.l2)
    w[col] += args.is_ect_offset
    env = _env()
    seeds = range(VALIDATION, VALIDATION + args.validation)
    ms = np.array([run_episode(env, distill.ScorerPolicy(w, names), seed=0, options={"project_seed": s}).makespan
                   for s in seeds])
    ect = np.array([run_episode(env, ECTPolicy(), seed=0, options={"project_seed": s}).makespan for s in seeds])
    d = ms - ect
    print(f"{args.features} features, {len(data)} decisions: {ms.mean():.2f} on {len(seeds)} validation projects "
          f"(ect {ect.mean():.2f}; diff {d.mean():+.2f} +- {1.96 * d.std() / np.sqrt(len(d)):.2f})")


if __name__ == "__main__":
    main()
