"""The tables and curves of docs/experiments.md, from the committed results (examples/rl/results/).

    python examples/rl/train.py report

Every number is recomputed from the JSON files: ``baselines-*.json`` (each baseline's makespan
on each test project) and ``runs/*.json`` (a training run: its settings, curve and test
makespans; its model is the ``.zip`` beside it, a learned rule's weights are in the JSON).
A run's test mean is over the projects it finished (an episode still running after 1500
steps is unfinished and counted apart); intervals over seeds are Student-t 95 % intervals
of the per-seed means.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "examples" / "rl" / "results"
RUNS = RESULTS / "runs"
IMG = ROOT / "docs" / "img"
DOC = ROOT / "docs" / "experiments.md"

BASELINES = {
    "random": "random — a random valid assignment (online)",
    "greedy": "greedy — the paper's: fastest valid assignment now (online)",
    "ect": "ect — earliest completion time, 3-job window (online)",
    "cpsat-window": "cpsat-window — CP-SAT re-solving the 3 visible jobs at every decision (online)",
    "ect-early": "ect-early — ECT list scheduler, 3-job window, robots committed ahead (not online)",
    "ect-full": "ect-full — ECT seeing all 50 jobs (not online)",
    "cpsat-offline": "cpsat-offline — CP-SAT, whole project, replayed (not online)",
}
ALGO_NAMES = {"ppo": "PPO", "maskppo": "MaskablePPO", "a2c": "A2C", "ddpg": "DDPG", "sac": "SAC", "td3": "TD3",
              "rule": "learned rule (CEM)"}


#: results that are not training runs (no curve, no env steps): the rollout planner, the policy distilled from it
#: and that policy fine-tuned on the makespan (finetune.py)
PLANNERS = ("rollout", "distilled", "finetuned")
#: the order of their rows
_PLANNER_ORDER = {"rollout": 0, "distilled": 1, "finetuned": 2}


def interval(values) -> tuple[float, float]:
    """Mean and half-width of the 95 % Student-t interval (0 for one value)."""
    from scipy import stats

    a = np.asarray(values, dtype=float)
    if len(a) < 2:
        return float(a.mean()), 0.0
    return float(a.mean()), float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / np.sqrt(len(a)))


def finished(makespans) -> list[float]:
    return [m for m in makespans if m is not None]


def load_runs() -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(RUNS.glob("*.json"))]


def baseline_table(tag: str) -> tuple[list[str], dict]:
    path = RESULTS / f"baselines-{tag}.json"
    if not path.exists():
        return [f"(no {path.name} yet)"], {}
    data = json.loads(path.read_text())
    rows = data["results"]
    ect = np.mean(rows["ect"])
    lines = ["| baseline | mean makespan | 95 % interval (projects) | std | min | max | vs ect |",
             "|---|---|---|---|---|---|---|"]
    for key, label in BASELINES.items():
        if key not in rows:
            continue
        a = np.asarray(rows[key], dtype=float)
        m, h = interval(a)
        extra = ""
        if key == "cpsat-offline":
            solved = sum(1 for s in rows["cpsat-offline_status"] if s in ("optimal", "feasible"))
            extra = f" ({data['cpsat_offline_limit']:g} s, 1 worker; {solved}/{len(a)} solved)"
        if key == "cpsat-window":
            bad, n = rows.get("cpsat-window_not_optimal", [0, 0])
            extra = f" ({data['cpsat_window_limit']:g} s per decision; {n - bad}/{n} solves optimal)"
        lines.append(f"| {label}{extra} | {m:.1f} | ± {h:.1f} | {a.std(ddof=1):.1f} | {a.min():.0f} | {a.max():.0f} | "
                     f"{100 * (m - ect) / ect:+.1f} % |")
    if "cpsat-offline_lower_bound" in rows:
        b = [v for v in rows["cpsat-offline_lower_bound"] if v is not None]
        if b and max(b) > 0:
            lines.append(f"| CP-SAT lower bound (a bound, not a schedule) | {np.mean(b):.1f} | | | {min(b):.0f} | "
                         f"{max(b):.0f} | |")
    return lines, rows


def group_key(run: dict) -> tuple:
    s = run["spec"]
    return (s["algo"], s["distances"], s["query"], s["reward"], s["state"]) + \
        ((s["variant"],) if s.get("variant") else ())


def groups(runs: list[dict]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = defaultdict(list)
    for r in runs:
        out[group_key(r)].append(r)
    return out


def groups_by(runs: list[dict], key) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = defaultdict(list)
    for r in runs:
        out[key(r)].append(r)
    return out


def describe(key: tuple, members: list[dict], ect: float | None, rnd: float | None) -> str:
    algo, distances, query, reward, state = key[:5]
    means = [np.mean(finished(r["test_makespans"])) if finished(r["test_makespans"]) else np.nan for r in members]
    unfinished = sum(len(r["test_makespans"]) - len(finished(r["test_makespans"])) for r in members)
    total = sum(len(r["test_makespans"]) for r in members)
    ok = [m for m in means if np.isfinite(m)]
    if ok:
        m, h = interval(ok)
        value = f"{m:.1f} | ± {h:.1f}" if len(ok) > 1 else f"{m:.1f} | (1 seed)"
    else:
        m, value = np.nan, "— | —"
    steps = sorted({r["timesteps"] for r in members})
    minutes = np.mean([r["seconds"] for r in members]) / 60
    vs = lambda ref: f"{100 * (m - ref) / ref:+.1f} %" if ref and np.isfinite(m) else "—"  # noqa: E731
    seeds = ",".join(str(r["seed"]) for r in members)
    return (f"| {ALGO_NAMES[algo]} | {'yes' if algo == 'maskppo' else 'no'} | {query} | {reward} | "
            f"{'yes' if distances else 'no'} | {seeds} | {'/'.join(f'{s // 1000}k' for s in steps)} | {minutes:.1f} | "
            f"{value} | {unfinished}/{total} | {vs(rnd)} | {vs(ect)} |")


HEADER = ["| agent | mask | query | reward | distances | seeds | steps | min/run | mean makespan | 95 % interval "
          "(seeds) | unfinished | vs random | vs ect |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]


def report() -> None:
    runs = load_runs()
    planners = [r for r in runs if r["spec"]["algo"] in PLANNERS]
    runs = [r for r in runs if r["spec"]["algo"] not in PLANNERS]
    g = groups([r for r in runs if r["spec"]["algo"] != "rule" and not r["spec"].get("variant")])
    imitation = groups([r for r in runs if r["spec"].get("variant")])
    dist_lines, dist = baseline_table("dist")
    nodist_lines, nodist = baseline_table("nodist")
    ect_d = float(np.mean(dist["ect"])) if dist else None
    rnd_d = float(np.mean(dist["random"])) if dist else None
    ect_n = float(np.mean(nodist["ect"])) if nodist else None
    rnd_n = float(np.mean(nodist["random"])) if nodist else None

    paper = HEADER[:]
    for key in sorted(g):
        algo, distances, query, reward, state = key
        paper_like = algo != "maskppo" and query == "step" and reward in ("expanded", "base") and state == "paper"
        if paper_like:
            paper.append(describe(key, g[key], ect_d if distances else ect_n, rnd_d if distances else rnd_n))
    ablation = HEADER[:]
    for algo in ("ppo", "maskppo"):
        for query in ("step", "event"):
            for reward in ("expanded", "makespan"):
                key = (algo, True, query, reward, "paper")
                if key in g:
                    ablation.append(describe(key, g[key], ect_d, rnd_d))
    state = HEADER[:]
    state[0] = state[0].replace("| agent |", "| agent | state |")
    state[1] = "|---" + state[1]
    for st in ("paper", "full"):
        key = ("maskppo", True, "event", "makespan", st)
        if key in g:
            state.append(describe(key, g[key], ect_d, rnd_d).replace("| MaskablePPO |", f"| MaskablePPO | {st} |", 1))
    long_runs = [json.loads(p.read_text()) for p in sorted((RESULTS / "long").glob("*.json"))]
    longer = [HEADER[0].replace("| agent |", "| agent | state |"), "|---" + HEADER[1]]
    for key, members in sorted(groups(long_runs).items()):
        row = describe(key, members, ect_d if key[1] else ect_n, rnd_d if key[1] else rnd_n)
        longer.append(row.replace(f"| {ALGO_NAMES[key[0]]} |", f"| {ALGO_NAMES[key[0]]} | {key[4]} |", 1))
    learned = ["| policy | seeds | mean makespan | 95 % interval (seeds) | per-seed means | vs ect | search time |",
               "|---|---|---|---|---|---|---|"]
    if ect_d:
        learned.append(f"| ect (the target: 5 % below is {0.95 * ect_d:.1f}) | — | {ect_d:.1f} | (deterministic) | — | "
                       f"+0.0 % | — |")
    rules = [r for r in runs if r["spec"]["algo"] == "rule"]
    if rules:
        means = [float(np.mean(r["test_makespans"])) for r in rules]
        m, h = interval(means)
        learned.append(f"| learned rule (CEM over ECT's key; {rules[0]['generations']} generations x "
                       f"{rules[0]['population']} x {rules[0]['projects_per_generation']} projects) | "
                       f"{','.join(str(r['seed']) for r in rules)} | {m:.1f} | ± {h:.1f} | "
                       f"{', '.join(f'{v:.1f}' for v in means)} | "
                       f"{100 * (m - ect_d) / ect_d:+.1f} % | {np.mean([r['seconds'] for r in rules]) / 60:.1f} min |"
                       if ect_d else "")
    for key in sorted(imitation):
        members = imitation[key]
        means = [float(np.mean(finished(r["test_makespans"]))) for r in members]
        m, h = interval(means)
        variant = key[5]
        what = ("behaviour cloning of the learned rule" if variant == "bc" else
                "behaviour cloning, then MaskablePPO fine-tuning")
        r0 = members[0]
        learned.append(f"| {what} (MaskablePPO MlpPolicy 128 x 128, full state + projections; "
                       f"{r0['teacher_decisions']} teacher decisions, {r0['bc_epochs']} epochs"
                       f"{'' if variant == 'bc' else ', ' + str(r0['timesteps'] // 1000) + 'k PPO steps'}) | "
                       f"{','.join(str(r['seed']) for r in members)} | {m:.1f} | "
                       f"{f'± {h:.1f}' if len(means) > 1 else '(1 seed)'} | {', '.join(f'{v:.1f}' for v in means)} | "
                       f"{100 * (m - ect_d) / ect_d:+.1f} % | {np.mean([r['seconds'] for r in members]) / 60:.1f} min |"
                       if ect_d else "")
    commands = []
    for key, members in sorted(groups_by(planners, lambda r: (r["spec"]["algo"],) + tuple(
            json.dumps(r["spec"].get(k)) for k in ("samples", "horizon", "score")) + (
            len(r.get("features", ())), json.dumps([r.get("teacher", {}).get(k) for k in ("samples", "horizon")] +
                                                   [r.get(k) for k in ("iterations", "projects_per_round")]),
            r["spec"].get("method") or "")  # fine-tuned: "es" (None in the first runs) or "reinforce"
            ).items(), key=lambda kv: (_PLANNER_ORDER[kv[0][0]], kv[0][4], json.loads(kv[0][5])[2] or 0,
                                      -(json.loads(kv[0][5])[1] or 0))):  # the planner, then the scorers as run
        if not ect_d:
            break
        members.sort(key=lambda r: r["seed"])
        means = [float(np.mean(r["test_makespans"])) for r in members]
        m, h = interval(means)
        seeds = ",".join(str(r["seed"]) for r in members)
        value = f"± {h:.1f}" if len(means) > 1 else "(1 seed)"
        if key[0] == "rollout":
            sp = members[0]["spec"]
            what = (f"rollout planner, not learned (ECT base, {sp['samples']} sampled futures, horizon "
                    f"{'all' if sp['horizon'] is None else sp['horizon']} jobs, score: mean robot free time; online)")
            took = f"none ({np.mean([r['seconds'] for r in members]) / 60:.1f} min per 100 test projects)"
            commands.append(f"* {what.split(' (')[0]}: `python examples/rl/rollout.py evaluate --samples {sp['samples']} "
                            f"--horizon {-1 if sp['horizon'] is None else sp['horizon']} --score {sp['score']} --seed S "
                            f"--out examples/rl/results/runs/{members[0]['name'].rsplit('-s', 1)[0]}-sS.json` "
                            f"(S = {seeds}); re-evaluate: `python examples/rl/train.py evaluate "
                            f"examples/rl/results/runs/{members[0]['name']}.json --projects 0..99`")
        elif key[0] == "finetuned":
            r0 = members[0]
            b, t = r0["budget"], r0["teacher"]
            es = b.get("method", "es") == "es"
            how = (f"antithetic ES with common random numbers, {b['iterations']} iterations x {b['pairs']} pairs x "
                   f"{b['batch']} training projects, sigma {b['sigma']:g}" if es else
                   f"REINFORCE, softmax over the scores at temperature {b['tau']:g}, the greedy scorer on the same "
                   f"project as baseline, {b['iterations']} iterations x {b['batch']} training projects x "
                   f"{b['pairs']} samples")
            what = (f"learned: the distilled scorer (teacher {t['samples']} samples, horizon {t['horizon']}) fine-tuned on the "
                    f"makespan: {how}, Adam {b['lr']:g} "
                    f"({b['episodes']} episodes per seed); kept by {b['validation_projects']} validation projects, "
                    f"paired with the start: iteration {', '.join(str(r['kept_iteration']) for r in members)} "
                    "(-1: the start)")
            took = f"{np.mean([r['seconds'] for r in members]) / 60:.1f} min (+ the distillation)"
            commands.append(f"* fine-tuned scorer: `python examples/rl/finetune.py --start examples/rl/results/runs/"
                            f"{r0['start']['run'].rsplit('-s', 1)[0]}-sS.json --seed S --iterations {b['iterations']} "
                            + ("" if es else "--method reinforce ") +
                            f"--pairs {b['pairs']} --batch {b['batch']} "
                            + (f"--sigma {b['sigma']:g}" if es else f"--tau {b['tau']:g}") + f" --lr {b['lr']:g} "
                            f"--validation {b['validation_projects']} --val-every {b['val_every']} --workers "
                            f"{b['workers']}` (S = {seeds}); re-evaluate: `python examples/rl/train.py evaluate "
                            f"examples/rl/results/runs/{r0['name']}.json --projects 0..99`")
        else:
            r0 = members[0]
            t = r0["teacher"]
            what = (f"learned: linear scorer over actions distilled from the rollout planner ({len(r0['features'])} "
                    f"features; " + (f"DAgger, {r0['iterations']} rounds x {r0['projects_per_round']} training projects"
                                     if r0["iterations"] > 1 else
                                     f"the teacher's trajectories on {r0['projects_per_round']} training projects") +
                    f" ({r0['history'][-1]['decisions']} decisions"
                    + (f"; round kept, by {r0['validation_projects']} validation projects: "
                       f"{', '.join(str(r['round']) for r in members)}" if r0["iterations"] > 1 else "") + "), "
                    f"teacher {t['samples']} samples, horizon {t['horizon']})")
            took = f"{np.mean([r['seconds'] for r in members]) / 60:.1f} min"
            extended = len(r0["features"]) > 18
            what = what.replace("features;", "features: the 18 and a two-job lookahead;" if extended else "features;")
            commands.append(f"* distilled scorer{' (two-job lookahead)' if extended else ''}: `python examples/rl/"
                            f"distill.py --seed S --iterations {r0['iterations']} --projects {r0['projects_per_round']} "
                            f"--validation {r0['validation_projects']} --l2 {r0['l2']:g}"
                            f"{'' if (t['samples'], t['horizon']) == (64, 3) else ' --samples ' + str(t['samples'])}"
                            f"{'' if (t['samples'], t['horizon']) == (64, 3) else ' --horizon ' + str(t['horizon'])}"
                            f"{' --features extended' if extended else ''}"
                            f"{' --workers 2' if (t['samples'], t['horizon']) != (64, 3) else ''}` (S = {seeds}); "
                            "re-evaluate: "
                            f"`python examples/rl/train.py evaluate examples/rl/results/runs/{r0['name']}.json "
                            f"--projects 0..99`")
        learned.append(f"| {what} | {seeds} | {m:.1f} | {value} | {', '.join(f'{v:.1f}' for v in means)} | "
                       f"{100 * (m - ect_d) / ect_d:+.1f} % | {took} |")
    if commands:
        learned += ["", "Commands for the rows below the CEM rule's:", ""] + commands
    trained = [r for r in runs + long_runs if r["spec"]["algo"] != "rule"]
    budget = [f"* {len(trained)} training runs ({sum(1 for r in trained if not r['spec'].get('variant'))} from scratch), "
              f"{sum(r['timesteps'] for r in trained) / 1e6:.2f} M env steps in all, "
              f"{sum(r['seconds'] for r in trained) / 3600:.2f} h of training wall time and "
              f"{sum(r.get('eval_seconds', 0) for r in trained) / 3600:.2f} h of test evaluation (two to four runs at a "
              f"time, each one learner process and 2 env workers);",
              "* baselines: "
              f"{', '.join(f'{k} {v:.0f} s' for k, v in json.loads((RESULTS / 'baselines-dist.json').read_text())['seconds'].items())}"
              f" with distances (100 projects; CP-SAT 1 worker);" if (RESULTS / "baselines-dist.json").exists() else "",
              f"* training speed with 2 subprocess workers on the loaded machine: "
              f"{min(r['steps_per_second'] for r in trained if 'steps_per_second' in r):.0f}–"
              f"{max(r['steps_per_second'] for r in trained if 'steps_per_second' in r):.0f} env steps/s per run "
              f"(learner included);" if any("steps_per_second" in r for r in trained) else "",
              f"* {len(rules)} CEM rule searches, {sum(r['seconds'] for r in rules) / 60:.0f} min in all" +
              ("." if not planners else
               f"; {sum(1 for r in planners if r['spec']['algo'] == 'rollout')} rollout-planner evaluations "
               f"(100 test projects each), {sum(r['seconds'] for r in planners if r['spec']['algo'] == 'rollout') / 60:.0f}"
               f" min in all; {sum(1 for r in planners if r['spec']['algo'] == 'distilled')} distillations (teacher "
               f"labels, fits, validation; test evaluation not included), "
               f"{sum(r['seconds'] for r in planners if r['spec']['algo'] == 'distilled') / 60:.0f} min in all"
               + (f"; {sum(1 for r in planners if r['spec']['algo'] == 'finetuned')} fine-tunings (test evaluation not "
                  f"included), {sum(r['seconds'] for r in planners if r['spec']['algo'] == 'finetuned') / 60:.0f} min "
                  "in all" if any(r["spec"]["algo"] == "finetuned" for r in planners) else "") + " "
               "(one run at a time, at most 2 processes, `nice -n 19`"
               + (", the fine-tunings `nice -n 10`" if any(r["spec"]["algo"] == "finetuned" for r in planners) else "")
               + ", on a machine busy with other benchmarks).")]
    blocks = {"budget": budget, "baselines-dist": dist_lines, "baselines-nodist": nodist_lines, "paper": paper, "ablation": ablation,
              "learned": learned, "state": state, "long": longer}
    text = DOC.read_text(encoding="utf-8")
    for name, lines in blocks.items():
        start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        if start in text and end in text:
            head, rest = text.split(start, 1)
            _, tail = rest.split(end, 1)
            text = f"{head}{start}\n" + "\n".join(lines) + f"\n{end}{tail}"
        print(f"## {name}\n" + "\n".join(lines) + "\n")
    DOC.write_text(text, encoding="utf-8")
    curves(g, dist, groups(long_runs), imitation)


def binned(run: dict, edges: np.ndarray) -> np.ndarray:
    """The mean training makespan of the episodes ending in each bin of timesteps (NaN: none finished)."""
    c = np.asarray([row for row in run["curve"]], dtype=float)
    out = np.full(len(edges) - 1, np.nan)
    if not len(c):
        return out
    for i in range(len(edges) - 1):
        sel = (c[:, 0] > edges[i]) & (c[:, 0] <= edges[i + 1]) & np.isfinite(c[:, 2])
        if sel.any():
            out[i] = c[sel, 2].mean()
    return out


def curves(g: dict, dist: dict, long_g: dict | None = None, imitation: dict | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    IMG.mkdir(parents=True, exist_ok=True)

    def panel(ax, members, title, base=None):
        base = dist if base is None else base
        top = max(r["timesteps"] for r in members)
        edges = np.linspace(0, top, 21)
        x = 0.5 * (edges[1:] + edges[:-1])
        ys = np.asarray([binned(r, edges) for r in members])
        import warnings

        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(ys, axis=0)
            lo, hi = np.nanmin(ys, axis=0), np.nanmax(ys, axis=0)
        ax.fill_between(x, lo, hi, color="C0", alpha=0.25, label=f"min-max over {len(members)} seed(s)")
        ax.plot(x, mean, color="C0", label="mean over seeds")
        for name, color in (("random", "C3"), ("greedy", "C1"), ("ect", "C2")):
            if base:
                ax.axhline(np.mean(base[name]), color=color, linestyle="--", linewidth=1, label=f"{name} (test)")
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("timesteps", fontsize=7)
        ax.set_ylabel("training makespan", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_ylim(150, 700)

    cells = [(a, q, r) for a in ("ppo", "maskppo") for q in ("step", "event") for r in ("expanded", "makespan")]
    if any((a, True, q, r, "paper") in g for a, q, r in cells):
        fig, axes = plt.subplots(2, 4, figsize=(14, 6))
        for ax, (a, q, r) in zip(axes.ravel(), cells, strict=True):
            members = g.get((a, True, q, r, "paper"))
            if members:
                panel(ax, members, f"{ALGO_NAMES[a]}, query={q}, reward={r}")
        axes[0, 0].legend(fontsize=6)
        fig.suptitle("Ablation with distances: training makespan per episode (20 bins)")
        fig.tight_layout()
        fig.savefig(IMG / "rl-ablation.png", dpi=100)
        plt.close(fig)
    extra = {**{k + ("long",): v for k, v in (long_g or {}).items()},
             **{k: v for k, v in (imitation or {}).items() if any(r["curve"] for r in v)}}
    full = ("maskppo", True, "event", "makespan", "full")
    if full in g:
        extra[full] = g[full]
    if extra:
        keys = sorted(extra)
        fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.4), squeeze=False)
        for ax, k in zip(axes[0], keys, strict=True):
            label = {"bc": "cloned", "bc-ppo": "cloned + PPO fine-tuning"}.get(k[5] if len(k) > 5 else "", "")
            panel(ax, extra[k], f"{ALGO_NAMES[k[0]]}, query={k[2]}, reward={k[3]}\nstate={k[4]}"
                                f"{', ' + label if label else ''}, {max(r['timesteps'] for r in extra[k]) // 1000}k steps")
        axes[0, 0].legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(IMG / "rl-extra.png", dpi=100)
        plt.close(fig)
    paper_keys = [k for k in g if k[0] not in ("maskppo",) and k[2] == "step" and k[3] in ("expanded", "base")
                  and k[4] == "paper"]
    if paper_keys:
        paper_keys.sort()
        rows = (len(paper_keys) + 3) // 4
        fig, axes = plt.subplots(rows, 4, figsize=(14, 3.3 * rows), squeeze=False)
        for ax in axes.ravel()[len(paper_keys):]:
            ax.axis("off")
        for ax, k in zip(axes.ravel(), paper_keys, strict=False):
            nodist = json.loads((RESULTS / "baselines-nodist.json").read_text())["results"] \
                if not k[1] and (RESULTS / "baselines-nodist.json").exists() else {}
            panel(ax, g[k], f"{ALGO_NAMES[k[0]]}, eq. {'6' if k[3] == 'expanded' else '5'}, "
                            f"{'distances' if k[1] else 'no distances'}", None if k[1] else nodist)
            if not k[1]:
                ax.set_ylim(0, 200)
        axes[0, 0].legend(fontsize=6)
        fig.suptitle("The paper's configuration (every time step, no mask, the paper's state)")
        fig.tight_layout()
        fig.savefig(IMG / "rl-paper.png", dpi=100)
        plt.close(fig)


if __name__ == "__main__":
    report()
