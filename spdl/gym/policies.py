"""Baseline policies acting in :class:`spdl.gym.AssemblyEnv`: random, greedy, ECT, schedule replay.

A policy is called with the environment (``policy(env) -> action``) and sees what
an online scheduler sees: the visible queue, which robots are idle, and for busy
robots their *projected* end (the duration statistic, not the sampled
duration). ``greedy`` and ``ect`` are the rules of :mod:`spdl.scheduling.dispatch` applied to
the visible queue at the current time:

* ``greedy`` takes the valid assignment with the shortest processing time
  (ignoring travel, as the dispatcher does), over the whole visible queue;
* ``ect`` plans the visible jobs as the list scheduler would — repeatedly the
  (job, option) that completes earliest, travel included, robots that are busy
  counted as free at their projected end — and assigns the first planned job
  whose robots are idle now; if there is none it waits for the robots it planned for.

``ReplayPolicy(schedule)`` follows a schedule (e.g. CP-SAT's): each job with the
schedule's plan and robots, each robot's jobs in the schedule's order, every job as
soon as its robots are idle and its predecessors done (the schedule left-justified
under the environment's semantics). On a deterministic model whose schedule needs
no robot to set off before all robots of its next job are free and its predecessors
done (which holds for single-robot jobs without precedence and for the examples),
the replay reproduces the schedule's makespan exactly, or improves on a schedule
with slack; docs/backends/gym.md explains the exception.
"""

from __future__ import annotations

import numpy as np

from spdl.scheduling.schedule import Schedule, operation_keys


class Policy:
    """``policy(env) -> action``; :meth:`reset` is called at the start of each episode."""

    name = "policy"

    def reset(self, env, seed: int | None = None) -> None:  # noqa: B027 - optional hook
        pass

    def __call__(self, env) -> int:
        raise NotImplementedError


def _fallback(env) -> int:
    """The first valid action (an assignment if any)."""
    mask = env._mask
    valid = np.flatnonzero(mask[: env.wait_action])
    return int(valid[0]) if len(valid) else env.wait_action


class RandomPolicy(Policy):
    """A uniformly random valid assignment; waits only when no assignment is possible
    (``include_wait=True``: uniformly over every valid action, wait included)."""

    name = "random"

    def __init__(self, seed: int | None = None, include_wait: bool = False):
        self.rng = np.random.default_rng(seed)
        self.include_wait = include_wait

    def reset(self, env, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def __call__(self, env) -> int:
        env = env.unwrapped
        mask = env._mask
        valid = np.flatnonzero(mask if self.include_wait else mask[: env.wait_action])
        if not len(valid):
            return env.wait_action
        return int(valid[self.rng.integers(len(valid))])


class _Planner(Policy):
    def _estimates(self, env):
        sim = env.sim
        now = sim.now
        free = [(max(sim.proj_free[r], now + 1) if sim.free_at[r] > now else now) for r in range(sim.n_robots)]
        return free, list(sim.loc)

    def _choice(self, env, candidates, free, loc):
        """The best (key, slot, job, option index, option, start) among ``candidates`` = [(slot, job)]."""
        sim = env.sim
        K = env.options_per_slot
        best = None
        for s, j in candidates:
            options = sim.jobs[j].options
            for k in range(min(K, len(options))):
                o = options[k]
                if not sim.allowed(j, o):
                    continue
                start = sim.projected_start(j, o, free, loc)
                key = self._key(start, o, j)
                if best is None or key < best[0]:
                    best = (key, s, j, k, o, start)
        return best

    def _claim(self, env, choice, free, loc) -> int:
        _, _, j, _, o, start = choice
        end_loc = env.sim.jobs[j].end
        bits = 0
        for r in o.robots:
            free[r] = start + o.duration
            if end_loc != env.sim.loc_none:
                loc[r] = end_loc
            bits |= 1 << r
        return bits


class GreedyPolicy(_Planner):
    """The paper's greedy: the best robots for a job at this time step, with no thought for later jobs.

    By default (``wait=False``) it takes, among the valid assignments (idle robots), the
    one with the shortest processing time (ties: earliest start, then arrival order);
    like :mod:`spdl.scheduling.dispatch`'s greedy it ignores where robots are. With ``wait=True``
    it plans the visible jobs in arrival order with their fastest robots, busy or not,
    as the list scheduler does, and waits for the robots it planned for; in the
    environment, where a job waiting for a busy robot keeps its place in the visible
    queue, that is much weaker (docs/backends/gym.md).
    """

    name = "greedy"

    def __init__(self, wait: bool = False):
        self.wait = wait

    @staticmethod
    def _key(start, o, j):
        return (o.duration, start)

    def __call__(self, env) -> int:
        env = env.unwrapped
        sim = env.sim
        mask = env._mask
        K = env.options_per_slot
        if not self.wait:
            best = None
            for s, j in enumerate(sim.visible):
                options = sim.jobs[j].options
                for k in range(min(K, len(options))):
                    if mask[s * K + k]:
                        o = options[k]
                        key = (o.duration, sim.projected_start(j, o), s)
                        if best is None or key < best[0]:
                            best = (key, s * K + k)
            return best[1] if best is not None else env.wait_action
        free, loc = self._estimates(env)
        claimed = 0
        for s, j in enumerate(sim.visible):
            choice = self._choice(env, [(s, j)], free, loc)
            if choice is None:
                continue
            action = s * K + choice[3]
            if not (choice[4].bits & claimed) and mask[action]:
                return action
            claimed |= self._claim(env, choice, free, loc)
        return env.wait_action if mask[env.wait_action] else _fallback(env)


class ECTPolicy(_Planner):
    """Earliest completion time: the visible (job, option) that completes first, travel included."""

    name = "ect"

    @staticmethod
    def _key(start, o, j):
        return (start + o.duration, o.duration, j)

    def __call__(self, env) -> int:
        env = env.unwrapped
        sim = env.sim
        mask = env._mask
        K = env.options_per_slot
        free, loc = self._estimates(env)
        claimed = 0
        remaining = list(enumerate(sim.visible))
        while remaining:
            choice = self._choice(env, remaining, free, loc)
            if choice is None:
                break
            action = choice[1] * K + choice[3]
            if not (choice[4].bits & claimed) and mask[action]:
                return action
            claimed |= self._claim(env, choice, free, loc)
            remaining = [(s, j) for s, j in remaining if j != choice[2]]
        return env.wait_action if mask[env.wait_action] else _fallback(env)


class ReplayPolicy(Policy):
    """Follow ``schedule``: its plans and robots, each robot's jobs in its order, as early as possible.

    When nothing of the schedule can be followed and nothing is running (the schedule
    does not fit the episode, e.g. a job it names is missing or not visible), the policy
    deviates with the first valid assignment and counts it in :attr:`deviations`.
    """

    name = "replay"

    def __init__(self, schedule: Schedule):
        self.schedule = schedule
        self.deviations = 0
        self._env_id = None

    def reset(self, env, seed: int | None = None) -> None:
        env = env.unwrapped
        sim = env.sim
        self.deviations = 0
        index = {spec.name: spec.index for spec in sim.jobs}
        self.plan: dict[int, int] = {}  # job index -> option index
        sequences: dict[int, list[tuple[float, float, int]]] = {}
        for entry in self.schedule.jobs:
            j = index.get(entry.job)
            if j is None:
                continue
            spec = sim.jobs[j]
            for k, o in enumerate(spec.options):
                plan = spec.plans[o.plan]
                if plan.name != entry.plan:
                    continue
                keys = operation_keys([op.operation for op in plan.operations])
                if all(entry.robots.get(key) == sim.robots[r].name for key, r in zip(keys, o.robots, strict=True)):
                    self.plan[j] = k
                    for r in o.robots:
                        sequences.setdefault(r, []).append((entry.start, entry.end, j))
                    break
        self.sequences = {r: [j for _, _, j in sorted(seq)] for r, seq in sequences.items()}
        self.order = sorted(self.plan, key=lambda j: next(e.start for e in self.schedule.jobs if index.get(e.job) == j))
        self.pointer = {r: 0 for r in self.sequences}
        self._env_id = id(sim)

    def __call__(self, env) -> int:
        env = env.unwrapped
        sim = env.sim
        if self._env_id != id(sim) or not hasattr(self, "plan"):
            self.reset(env)
        mask = env._mask
        assigned = sim.assigned
        for r, seq in self.sequences.items():
            p = self.pointer[r]
            while p < len(seq) and assigned[seq[p]] is not None:
                p += 1
            self.pointer[r] = p
        visible = set(sim.visible)
        for j in self.order:
            if assigned[j] is not None or j not in visible:
                continue
            k = self.plan[j]
            o = sim.jobs[j].options[k]
            if all(self.pointer[r] < len(self.sequences[r]) and self.sequences[r][self.pointer[r]] == j for r in o.robots):
                action = env.action_for(j, k)
                if action is not None and mask[action]:
                    return action
        if mask[env.wait_action] and sim.next_event() is not None:
            return env.wait_action
        if mask[: env.wait_action].any():
            self.deviations += 1
            return _fallback(env)
        return env.wait_action


POLICIES = ("random", "greedy", "ect")


def make_policy(name: str, seed: int | None = None) -> Policy:
    if name == "random":
        return RandomPolicy(seed)
    if name == "greedy":
        return GreedyPolicy()
    if name == "ect":
        return ECTPolicy()
    raise ValueError(f"unknown policy {name!r}; use one of {', '.join(POLICIES)} (or ReplayPolicy(schedule))")
