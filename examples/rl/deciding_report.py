"""Where the deciding runs stand (train.py ``deciding``): a table and a learning-curve figure from their files.

    python examples/rl/deciding_report.py

Reads ``results/deciding/``: a finished run's ``NAME.json`` or an unfinished one's ``NAME.ckpt.json``. Each
checkpoint holds the deterministic policy's makespans on the probe projects (the first 30 test projects), so
the curve is on held-out projects, paired with the baselines' makespans on the same projects
(``results/baselines-{dist,nodist}.json``). Per configuration: each seed's steps so far, its last and best
probe means, and the first checkpoint at which it beat greedy on them; the figure draws each configuration's
probe curve (mean over seeds, min-max band) against random, greedy and ECT. The table goes between the
``deciding`` markers of docs/experiments.md.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from report import DOC, IMG, RESULTS, interval  # noqa: E402

DECIDING = RESULTS / "deciding"
BASELINES = ("random", "greedy", "ect")


def load() -> list[dict]:
    """Each run once: its result when finished, else its latest checkpoint (``finished`` says which)."""
    runs: dict[str, dict] = {}
    for path in sorted(DECIDING.glob("*.json")):
        done = not path.name.endswith(".ckpt.json")
        data = json.loads(path.read_text())
        data["finished"] = done
        if done or data["name"] not in runs:
            runs[data["name"]] = data
    return list(runs.values())


def probe_means(run: dict) -> list[tuple[int, float, int]]:
    """(timesteps, mean makespan over the finished probe episodes, unfinished count) per checkpoint."""
    out = []
    for probe in run.get("probes", []):
        done = [m for m in probe["makespans"] if m is not None]
        out.append((probe["timesteps"], float(np.mean(done)) if done else float("nan"), len(probe["makespans"]) - len(done)))
    return out


def baselines(distances: bool, projects: list[int]) -> dict[str, float]:
    data = json.loads((RESULTS / f"baselines-{'dist' if distances else 'nodist'}.json").read_text())
    index = {p: i for i, p in enumerate(data["projects"])}
    return {name: float(np.mean([data["results"][name][index[p]] for p in projects])) for name in BASELINES}


def configuration(run: dict) -> tuple[str, bool]:
    return run["spec"]["algo"], bool(run["spec"]["distances"])


def table(runs: list[dict]) -> list[str]:
    lines = ["| agent | distances | seed | steps | state | last probe mean | best probe mean | greedy | ect | random "
             "| first beats greedy at |", "|---|---|---:|---:|---|---:|---:|---:|---:|---:|---|"]
    by_config: dict[tuple[str, bool], list[dict]] = defaultdict(list)
    for run in runs:
        by_config[configuration(run)].append(run)
    summary = []
    for (algo, distances), members in sorted(by_config.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        base = baselines(distances, members[0].get("probe_projects") or list(range(30)))
        lasts, finals = [], []
        for run in sorted(members, key=lambda r: r["seed"]):
            if run["finished"]:
                done = [m for m in run["test_makespans"] if m is not None]
                finals.append(float(np.mean(done)) if len(done) == len(run["test_makespans"]) else float("nan"))
            probes = probe_means(run)
            if not probes:
                continue
            last, best = probes[-1][1], min(p[1] for p in probes)
            lasts.append(last)
            beat = next((t for t, m, unfinished in probes if not unfinished and m < base["greedy"]), None)
            lines.append(f"| {algo.upper()} | {'yes' if distances else 'no'} | {run['seed']} | {run['timesteps']:,} | "
                         f"{'finished' if run['finished'] else 'checkpoint'} | {last:.1f} | {best:.1f} | "
                         f"{base['greedy']:.1f} | {base['ect']:.1f} | {base['random']:.1f} | "
                         f"{'—' if beat is None else f'{beat:,}'} |")
        running = len(members) - len(finals)
        if finals:
            full = baselines(distances, members[0].get("test_projects") or list(range(100)))
            mean, half = interval(finals)
            summary.append(f"{algo.upper()} {'with' if distances else 'without'} distances, finished runs: mean makespan "
                           f"{mean:.2f} on the {len(members[0].get('test_projects') or range(100))} test projects"
                           + (f" ± {half:.2f} (95 %, {len(finals)} seeds)" if len(finals) > 1 else " (1 seed)")
                           + f"; greedy {full['greedy']:.2f}, ECT {full['ect']:.2f}, random {full['random']:.2f} on the "
                           f"same projects; {running} run(s) of this configuration still training.")
        elif lasts:
            summary.append(f"{algo.upper()} {'with' if distances else 'without'} distances: no run finished yet "
                           f"({running} training).")
    return lines + [""] + summary


def figure(runs: list[dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_config: dict[tuple[str, bool], list[dict]] = defaultdict(list)
    for run in runs:
        if probe_means(run):
            by_config[configuration(run)].append(run)
    if not by_config:
        return None
    keys = sorted(by_config, key=lambda k: (k[1], k[0]))
    fig, axes = plt.subplots(1, len(keys), figsize=(5 * len(keys), 3.6), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        members = by_config[key]
        steps = sorted({t for run in members for t, _, _ in probe_means(run)})
        table_ = np.full((len(members), len(steps)), np.nan)
        for i, run in enumerate(members):
            for t, m, _ in probe_means(run):
                table_[i, steps.index(t)] = m
        with np.errstate(all="ignore"):
            mean, low, high = np.nanmean(table_, 0), np.nanmin(table_, 0), np.nanmax(table_, 0)
        ax.fill_between(steps, low, high, alpha=0.25, label=f"min-max over {len(members)} seed(s)")
        ax.plot(steps, mean, label="mean over seeds")
        base = baselines(key[1], members[0].get("probe_projects") or list(range(30)))
        for name, color in zip(BASELINES, ("C3", "C1", "C2"), strict=True):
            ax.axhline(base[name], color=color, linestyle="--", linewidth=1, label=f"{name}")
        ax.set_title(f"{key[0].upper()}, {'with' if key[1] else 'without'} distances: held-out probe", fontsize=9)
        ax.set_xlabel("env steps", fontsize=8)
        ax.set_ylabel("mean makespan, test projects 0-29", fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    IMG.mkdir(parents=True, exist_ok=True)
    path = IMG / "rl-deciding.png"
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)
    return path


def main() -> None:
    runs = load()
    lines = table(runs)
    print("\n".join(lines))
    text = DOC.read_text(encoding="utf-8")
    start, end = "<!-- deciding:start -->", "<!-- deciding:end -->"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n" + "\n".join(lines) + f"\n{end}{tail}"
        tmp = DOC.with_name(DOC.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(DOC)
    drawn = figure(runs)
    if drawn is not None:
        print(f"wrote {drawn}")


if __name__ == "__main__":
    main()
