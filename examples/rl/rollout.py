"""A Monte Carlo rollout (lookahead) policy over sampled futures: an online planner, and a teacher.

At every decision of the env (event queries, the 3-job window, robots committed when
idle) ``RolloutPolicy`` scores each valid action — every assignment of a visible job
to an idle robot, and ``wait`` when it is valid — by simulating the project on from
there with a base policy (``ect``) on ``samples`` *sampled* futures, and takes the
action of the lowest mean score (ties: the base policy's own action). ``horizon``: how
many unseen jobs a rollout plays (None: all); ``score``: ``"makespan"`` (the rollout's
end) or ``"sum"`` (the robots' mean free time when the rollout has assigned every job it
plays; with a short horizon far less noisy than the makespan — docs/experiments.md).
The committed runs: 64 samples, horizon 3, ``"sum"``. What it uses is what an online
policy may know:

* the visible queue (types, cells) and the robots (where they are, when each busy
  one will be free — its projected end, which equals the actual end here because the
  durations are constant);
* how many jobs are still to come (the scenario's job count minus the jobs seen);
* the scenario's *declared* distribution of the jobs not yet seen: the template mix
  (here an equal mix of the three types) and uniformly random cells of the region
  (here the 20 x 20 grid), drawn as :func:`spdl.semantics.scenario.sample_project`
  draws them. Never the project's actual future jobs.

The same sampled futures are used for every candidate action of a decision (common
random numbers); the samples are seeded by the policy's seed and the decision (the
clock and the number of jobs assigned), so an episode is deterministic and
re-evaluable.

The rollouts run on ``FastSim``, a small model of the env for this kind of project
(single-robot options, no precedence, constant durations, Manhattan travel at the
robots' speeds, rounded up): it reproduces the env's ECT schedules exactly on the 100
test projects (checked by ``python examples/rl/rollout.py check`` and a test). It is a
planner's internal model; the decisions are carried out in the env.

    python examples/rl/rollout.py check
    python examples/rl/rollout.py evaluate --samples 64 --horizon 3 --score sum --seed 0 --out results/runs/NAME.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from spdl.gym.policies import ECTPolicy, Policy, _fallback  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RUNS = ROOT / "examples" / "rl" / "results" / "runs"


class Layout:
    """What the rollouts need of an env in scenario mode: per template its options ``(robot, duration)``,
    the template mix, the grid, the robots' travel (Manhattan distance / speed, rounded up)."""

    def __init__(self, env):
        env = env.unwrapped
        sim = env.sim
        sc = env.scenario
        assert sc is not None, "the rollout policy samples futures from the env's scenario"
        from spdl import ir

        assert isinstance(sc.region, ir.Grid), "futures are sampled on a grid region"
        assert not sim.early, "robots committed when idle"
        self.K = env.options_per_slot
        self.templates = [[(o.robots[0], o.duration) for o in opts[: self.K]] for opts in env._template_options]
        assert all(len(o.robots) == 1 for opts in env._template_options for o in opts), "single-robot options"
        self.weights = np.asarray(env._weights, dtype=float)
        self.width, self.height, self.cell = sc.region.width, sc.region.height, sc.region.cell
        self.n_jobs = env.n_jobs
        self.visible = env.visible
        self.n_robots = sim.n_robots
        metric = getattr(env.model, "metric", None)
        assert metric is None or str(getattr(metric, "value", metric)) == "manhattan", metric
        self.speed = []
        for robot in sim.robots:
            speed = robot.speed if env.travel else None
            self.speed.append(None if speed is None else float(getattr(speed, "value", speed)) * sim.tick / self.cell)
        self.travel_on = env.travel and sim.instance.travel_on

    def travel(self, r: int, a: tuple[int, int], b: tuple[int, int]) -> int:
        s = self.speed[r]
        if not self.travel_on or s is None or a == b:
            return 0
        d = abs(a[0] - b[0]) + abs(a[1] - b[1])
        return math.ceil(d / s - 1e-9)

    def sample_future(self, rng: np.random.Generator, count: int) -> list[tuple[int, tuple[int, int]]]:
        """``count`` jobs from the declared distribution (``sample_project``'s draws: templates, then cells)."""
        kinds = rng.choice(len(self.templates), size=count, p=self.weights)
        xs = rng.integers(0, self.width, size=count)
        ys = rng.integers(0, self.height, size=count)
        return [(int(k), (int(x), int(y))) for k, x, y in zip(kinds, xs, ys, strict=True)]


class FastSim:
    """The env's rules for this kind of project, on plain lists (module docstring).

    State: ``now``; per robot ``free`` (the tick it is free) and ``loc`` (grid cell); ``queue``: the
    unassigned jobs in arrival order as ``(options, cell, t0)`` (``t0``: when it became visible, None
    before); the first ``visible`` are visible."""

    __slots__ = ("lay", "now", "free", "loc", "queue", "end")

    def __init__(self, lay: Layout, now: int, free: list[int], loc: list[tuple[int, int]], queue: list, end: int):
        self.lay, self.now, self.free, self.loc, self.queue, self.end = lay, now, free, loc, queue, end

    def copy(self) -> FastSim:
        return FastSim(self.lay, self.now, list(self.free), list(self.loc), list(self.queue), self.end)

    @classmethod
    def from_env(cls, env, future: list | None = None) -> FastSim:
        """The env's current state; the unseen jobs are ``future`` (sampled, or the true ones for a check)."""
        env = env.unwrapped
        sim = env.sim
        lay = env._rollout_layout if hasattr(env, "_rollout_layout") else None
        if lay is None:
            lay = env._rollout_layout = Layout(env)
        table = sim.locations
        loc = [_cell(table[i], lay.cell) for i in sim.loc]
        queue = []
        for j in sim.visible:
            spec = sim.jobs[j]
            queue.append(([(o.robots[0], o.duration) for o in spec.options[: lay.K]], _cell(table[spec.start], lay.cell),
                          sim.t0[j]))
        for k, cell in future or []:
            queue.append((lay.templates[k], cell, None))
        end = sim.makespan()
        return cls(lay, sim.now, list(sim.free_at), loc, queue, end)

    # -------------------------------------------------------------- the env's transitions
    def idle(self) -> list[bool]:
        now = self.now
        return [f <= now for f in self.free]

    def can_assign(self) -> bool:
        if not self.queue:
            return False
        now = self.now
        return any(f <= now for f in self.free)

    def settle(self) -> None:
        """Event queries: advance while no assignment is possible (the env's auto-advance)."""
        while self.queue and not any(f <= self.now for f in self.free):
            self.now = min(f for f in self.free if f > self.now)
        self._stamp()

    def _stamp(self) -> None:
        now = self.now
        q = self.queue
        for i in range(min(self.lay.visible, len(q))):
            if q[i][2] is None:
                q[i] = (q[i][0], q[i][1], now)

    def assign(self, slot: int, k: int) -> None:
        opts, cell, _ = self.queue.pop(slot)
        r, dur = opts[k]
        end = self.now + self.lay.travel(r, self.loc[r], cell) + dur
        self.free[r] = end
        self.loc[r] = cell
        if end > self.end:
            self.end = end
        self._stamp()
        self.settle()

    def wait(self) -> None:
        busy = [f for f in self.free if f > self.now]
        if busy:
            self.now = min(busy)
        self._stamp()
        self.settle()

    def can_wait(self) -> bool:
        return any(f > self.now for f in self.free)

    def actions(self) -> list[tuple[int, int] | None]:
        """The valid actions in the env's order: (slot, option) for idle robots, then None (wait) if valid."""
        now = self.now
        out: list[tuple[int, int] | None] = []
        for s in range(min(self.lay.visible, len(self.queue))):
            for k, (r, _) in enumerate(self.queue[s][0]):
                if self.free[r] <= now:
                    out.append((s, k))
        if self.can_wait() or not out:
            out.append(None)
        return out

    def apply(self, action: tuple[int, int] | None) -> None:
        if action is None:
            self.wait()
        else:
            self.assign(*action)

    def run(self, policy) -> int:
        """Play ``policy(sim) -> action`` to the end; the makespan."""
        self.settle()
        while self.queue:
            self.apply(policy(self))
        return self.end


def _cell(location, cell: float) -> tuple[int, int]:
    c = location.coords
    return (round(c[0] / cell), round(c[1] / cell))


def ect_action(sim: FastSim) -> tuple[int, int] | None:
    """``spdl.scheduling.rules.ECTRule`` on a FastSim: the same plan loop, keys and tie-breaks."""
    lay = sim.lay
    now = sim.now
    free0 = sim.free
    free = [(max(f, now + 1) if f > now else now) for f in free0]
    loc = list(sim.loc)
    travel = lay.travel
    remaining = list(range(min(lay.visible, len(sim.queue))))
    claimed = 0
    queue = sim.queue
    while remaining:
        best = None
        for s in remaining:
            opts, cell, _ = queue[s]
            for k, (r, dur) in enumerate(opts):
                start = max(free[r], now) + travel(r, loc[r], cell)
                key = (start + dur, dur, s)
                if best is None or key < best[0]:
                    best = (key, s, k, r, start + dur, cell)
        if best is None:
            break
        _, s, k, r, end, cell = best
        if not (claimed >> r) & 1 and free0[r] <= now:
            return s, k
        free[r] = end
        loc[r] = cell
        claimed |= 1 << r
        remaining.remove(s)
    if sim.can_wait():
        return None
    return sim.actions()[0]


class RolloutPolicy(Policy):
    """Monte Carlo rollouts over sampled futures with a base policy (module docstring)."""

    name = "rollout"

    def __init__(self, samples: int = 8, seed: int = 0, base=ect_action, horizon: int | None = None,
                 score: str = "makespan", margin: float = 0.0):
        self.samples = samples
        self.seed = seed
        self.base = base
        self.horizon = horizon
        self.score = score
        self.margin = margin
        self.last_scores: list[tuple[int, float]] = []

    def futures(self, env) -> list[list]:
        env = env.unwrapped
        sim = env.sim
        lay = env._rollout_layout if hasattr(env, "_rollout_layout") else None
        if lay is None:
            lay = env._rollout_layout = Layout(env)
        unseen = env.n_jobs - sim.n_assigned - len(sim.visible)
        if self.horizon is not None:
            unseen = min(unseen, self.horizon)
        rng = np.random.default_rng([self.seed, sim.now, sim.n_assigned])
        return [lay.sample_future(rng, unseen) for _ in range(self.samples)]

    def scores(self, env) -> tuple[list[int], list[float]]:
        """The valid actions (env encoding) and their mean rollout makespans."""
        env = env.unwrapped
        mask = env._mask
        K = env.options_per_slot
        valid = [int(a) for a in np.flatnonzero(mask)]
        futures = self.futures(env)
        totals = [0.0] * len(valid)
        for future in futures:
            root = FastSim.from_env(env, future)
            for i, a in enumerate(valid):
                sim = root.copy()
                sim.apply(None if a == env.wait_action else divmod(a, K))
                end = sim.run(self.base)
                totals[i] += end if self.score == "makespan" else sum(max(f, sim.now) for f in sim.free) / len(sim.free)
        return valid, [t / len(futures) for t in totals]

    def __call__(self, env) -> int:
        env = env.unwrapped
        valid, scores = self.scores(env)
        if not valid:
            return _fallback(env)
        base = self.base_action(env)
        best = valid.index(base) if base in valid else 0
        b = best
        for i, s in enumerate(scores):
            if s < scores[best] - 1e-9 and s < scores[b] - self.margin:
                best = i
        self.last_scores = list(zip(valid, scores, strict=True))
        return valid[best]

    def base_action(self, env) -> int:
        sim = FastSim.from_env(env)
        a = self.base(sim)
        return env.wait_action if a is None else a[0] * env.options_per_slot + a[1]


def make_rollout(spec: dict, seed: int) -> RolloutPolicy:
    """The rollout policy a run's ``spec`` describes (``train.py evaluate`` uses this)."""
    assert spec["base"] == "ect"
    return RolloutPolicy(spec["samples"], seed, horizon=spec["horizon"], score=spec["score"], margin=spec["margin"])


# ---------------------------------------------------------------------------------------------- commands
def _env():
    from train import paper_model

    from spdl.gym import AssemblyEnv

    return AssemblyEnv(paper_model(), query="event", travel=True, distances=True)


def check(projects: list[int]) -> bool:
    """FastSim + ect_action on the true jobs = the env's ECT, makespan for makespan."""
    from projects import project_jobs
    from train import test_project

    from spdl.gym.simulate import run_episode

    env = _env()
    lay = Layout(env)
    index = {t.name: i for i, t in enumerate(env._templates)}
    ok = True
    for s in projects:
        env_ms = run_episode(env, ECTPolicy(), seed=0, options={"project": test_project(s, True)}).makespan
        env.reset(seed=0, options={"project": test_project(s, True)})
        jobs = project_jobs(s)
        seen = len(env.unwrapped.sim.visible)
        future = [(index[t], (x, y)) for t, x, y in jobs[seen:]]
        fast = FastSim.from_env(env, future).run(ect_action)
        ok &= fast == env_ms
        if fast != env_ms:
            print(f"project {s}: env {env_ms}, fast {fast}")
    print("FastSim reproduces the env's ECT" if ok else "FastSim DIFFERS", f"on {len(projects)} projects")
    del lay
    return ok


def evaluate(policy: Policy, projects: list[int], verbose: bool = True) -> list[float]:
    from train import test_project

    from spdl.gym.simulate import run_episode

    env = _env()
    out = []
    for s in projects:
        t = time.perf_counter()
        out.append(run_episode(env, policy, seed=0, options={"project": test_project(s, True)}).makespan)
        if verbose:
            print(f"  project {s}: {out[-1]:.0f} ({time.perf_counter() - t:.1f} s)", flush=True)
    return out


def main() -> None:
    from projects import parse_range

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check")
    c.add_argument("--projects", default="0..99")
    e = sub.add_parser("evaluate")
    e.add_argument("--projects", default="0..99")
    e.add_argument("--samples", type=int, default=8)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--horizon", type=int, default=3, help="sampled future jobs per rollout (-1: all)")
    e.add_argument("--score", choices=("sum", "makespan"), default="sum")
    e.add_argument("--margin", type=float, default=0.0)
    e.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    projects = parse_range(args.projects)
    if args.cmd == "check":
        sys.exit(0 if check(projects) else 1)
    started = time.perf_counter()
    horizon = None if args.horizon < 0 else args.horizon
    spec = {"algo": "rollout", "base": "ect", "samples": args.samples, "horizon": horizon, "score": args.score,
            "margin": args.margin, "distances": True, "query": "event"}
    makespans = evaluate(make_rollout(spec, args.seed), projects)
    seconds = time.perf_counter() - started
    print(f"rollout (ect base, {args.samples} samples, horizon {horizon}, {args.score}, seed {args.seed}): mean "
          f"{np.mean(makespans):.2f} on {len(projects)} projects, {seconds:.0f} s")
    if args.out:
        name = args.out.stem
        meta = {"name": name, "spec": spec,
                "seed": args.seed, "seconds": round(seconds, 1), "test_projects": projects,
                "test_makespans": makespans}
        args.out.write_text(json.dumps(meta, separators=(",", ":")))


if __name__ == "__main__":
    main()
