"""The experiment's baselines, each defined once and named the same in every table (docs/experiments.md).

Online (the env's rules: robots committed when idle, the 3-job window, busy robots
known only by their projected end):

* ``random``  — :class:`spdl.gym.RandomPolicy` (``spdl.scheduling.rules.RandomRule``);
* ``greedy``  — :class:`spdl.gym.GreedyPolicy` (``GreedyRule``): the paper's greedy;
* ``ect``     — :class:`spdl.gym.ECTPolicy` (``ECTRule``) with the 3-job window:
  ``dispatch(project, "ect", window=3)`` gives the same schedule;
* ``cpsat-window`` — :class:`WindowCPSAT`: at every decision CP-SAT re-solves the
  visible jobs (which option, each robot's order; travel included; busy robots from
  their projected end) minimising their makespan, then sum of completions, and
  the policy commits the jobs that come first for idle robots — else waits. A
  short time limit (default 0.5 s) and one worker; the online "optimum-ish"
  reference (optimal for the window as it stands, blind to what comes next).

Not online, for reference:

* ``ect-full``  — ECT seeing the whole queue (the env with ``visible=50``): the
  value of knowing every job;
* ``ect-early`` — ``dispatch(project, "ect", window=3, commit="early")``: the list
  scheduler that commits robots *ahead*, while still busy, so a job planned for a
  busy robot leaves the window at once and the next job appears; the env cannot do
  that (``commit="idle"``), which is why it is not an online baseline. This is the
  "about 207" of issue 13 (docs/experiments.md);
* ``cpsat-offline`` — CP-SAT with the whole project and full knowledge, replayed in the env.
"""

from __future__ import annotations

from ortools.sat.python import cp_model

from spdl.gym.policies import Policy, _fallback


class WindowCPSAT(Policy):
    """Re-solve the visible jobs with CP-SAT at every decision (module docstring)."""

    name = "cpsat-window"

    def __init__(self, time_limit: float = 0.5, workers: int = 1, seed: int = 0):
        self.time_limit = time_limit
        self.workers = workers
        self.seed = seed
        self.solves = 0
        self.not_optimal = 0

    def __call__(self, env) -> int:
        env = env.unwrapped
        mask = env._mask
        if not mask[: env.wait_action].any():
            return env.wait_action
        plan = self.solve(env.sim, env.options_per_slot)
        K = env.options_per_slot
        slot = {j: s for s, j in enumerate(env.sim.visible)}
        for j, k in plan:
            a = slot[j] * K + k
            if mask[a]:
                return a
        if mask[env.wait_action] and env.sim.next_event() is not None:
            return env.wait_action
        return _fallback(env)

    def solve(self, sim, limit: int) -> list[tuple[int, int]]:
        """(job, option) of the jobs that are first in each of their robots' sequences, earliest start first."""
        now = sim.now
        visible = list(sim.visible)
        R = sim.n_robots
        free = [(max(sim.proj_free[r], now + 1) if sim.free_at[r] > now else now) for r in range(R)]
        horizon = max(free) + sum(max(o.duration for o in sim.jobs[j].options) for j in visible) + \
            sum(max(sim.travel(r, sim.loc[r], sim.jobs[j].start) for r in range(R)) + 200 for j in visible)
        m = cp_model.CpModel()
        x: dict[tuple[int, int], cp_model.IntVar] = {}
        start, end, on = {}, {}, {}
        for j in visible:
            options = sim.jobs[j].options
            lits = []
            start[j] = m.NewIntVar(now, horizon, f"s{j}")
            end[j] = m.NewIntVar(now, horizon, f"e{j}")
            dur = []
            for k in range(min(limit, len(options))):
                if sim.allowed(j, options[k]):
                    x[j, k] = m.NewBoolVar(f"x{j}_{k}")
                    lits.append(x[j, k])
                    dur.append(options[k].duration * x[j, k])
            m.AddExactlyOne(lits)
            m.Add(end[j] == start[j] + sum(dur))
            for r in range(R):
                uses = [x[j, k] for k in range(min(limit, len(options))) if (j, k) in x and r in options[k].robots]
                lit = m.NewBoolVar(f"on{j}_{r}")
                m.Add(sum(uses) == lit) if uses else m.Add(lit == 0)
                on[j, r] = lit
        first: dict[tuple[int, int], cp_model.IntVar] = {}
        for r in range(R):
            arcs = [(0, 0, m.NewBoolVar(f"idle{r}"))]
            for a, i in enumerate(visible, 1):
                arcs.append((a, a, ~on[i, r]))
                lit = m.NewBoolVar(f"f{r}_{i}")
                first[r, i] = lit
                arcs.append((0, a, lit))
                m.Add(start[i] >= free[r] + sim.travel(r, sim.loc[r], sim.jobs[i].start)).OnlyEnforceIf(lit)
                arcs.append((a, 0, m.NewBoolVar(f"l{r}_{i}")))
                for b, j in enumerate(visible, 1):
                    if i == j:
                        continue
                    lit = m.NewBoolVar(f"a{r}_{i}_{j}")
                    arcs.append((a, b, lit))
                    m.Add(start[j] >= end[i] + sim.travel(r, sim.jobs[i].end, sim.jobs[j].start)).OnlyEnforceIf(lit)
            m.AddCircuit(arcs)
        makespan = m.NewIntVar(now, horizon, "makespan")
        m.AddMaxEquality(makespan, [end[j] for j in visible])
        m.Minimize((len(visible) + 1) * horizon * makespan + sum(end[j] for j in visible))
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = self.time_limit
        solver.parameters.num_workers = self.workers
        solver.parameters.random_seed = self.seed
        status = solver.Solve(m)
        self.solves += 1
        if status != cp_model.OPTIMAL:
            self.not_optimal += 1
        if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            return []
        out = []
        for j in visible:
            k = next(k for (jj, k), v in x.items() if jj == j and solver.Value(v))
            robots = sim.jobs[j].options[k].robots
            if all(solver.Value(first[r, j]) for r in robots):
                out.append((solver.Value(start[j]), j, k))
        return [(j, k) for _, j, k in sorted(out)]
