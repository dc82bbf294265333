"""Policies against the exact optimum on small stochastic models (docs/uncertainty.md, "Against the optimum").

    python bench/optimum.py [--episodes 1000] [--workers 2]

For each model: the exact MDP value of the env (idle-commit policies, event queries), then ``mdp``,
``replan`` (``--threshold 0%``, 0.2 deterministic s per replan), ``replay`` and ``ect`` executed for the
same episodes (seed 0); the MDP policy's mean with its 99 % interval, and replan's mean as a ratio to
the optimum. The models are the test suite's (tests/mdp) and examples/block_and_post.spd.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import spdl
from spdl.execution.execute import ExecuteOptions, execute

ROOT = Path(__file__).resolve().parents[1]


def _text(path: Path, name: str) -> str:
    spec = importlib.util.spec_from_file_location(f"bench_models_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, name)


def models() -> dict[str, spdl.ir.Model]:
    tests = ROOT / "tests" / "mdp"
    return {
        "TABLES": spdl.loads(_text(tests / "test_gym_bridge.py", "TABLES")),
        "TRAVEL": spdl.loads(_text(tests / "test_gym_bridge.py", "TRAVEL")),
        "STOCHASTIC": spdl.loads(_text(tests / "conftest.py", "STOCHASTIC")),
        "block_and_post": spdl.load(ROOT / "examples" / "block_and_post.spd"),
    }


def exact_value(model) -> float:
    from spdl.gym.env import AssemblyEnv
    from spdl.mdp.gym_bridge import bridge_for

    env = AssemblyEnv(model, jobs="model", query="event", distances=False, observation="flat", reward="makespan")
    return float(bridge_for(env).value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    options = ExecuteOptions(threshold="0%", replan_time=0.2)
    print("| model | MDP value | `mdp` mean [99 % CI] | `replan` mean | replan / optimum | `replay` | `ect` | "
          "replans/ep |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    for name, model in models().items():
        started = time.perf_counter()
        value = exact_value(model)
        results = {r.policy: r.summary() for r in execute(model, ["mdp", "replan", "replay", "ect"], args.episodes, 0,
                                                           options=options, workers=args.workers)}
        low, high = results["mdp"]["mean_ci99"]
        print(f"| `{name}` | {value:.4f} | {results['mdp']['mean']:.3f} [{low:.3f}, {high:.3f}] | "
              f"{results['replan']['mean']:.3f} | **{results['replan']['mean'] / value:.3f}** | "
              f"{results['replay']['mean']:.3f} | {results['ect']['mean']:.3f} | "
              f"{results['replan']['replans_per_episode']:.2f} |  <!-- {time.perf_counter() - started:.0f} s -->",
              flush=True)


if __name__ == "__main__":
    main()
