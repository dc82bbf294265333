"""One semantics, every backend: generated small models on which the backends must agree.

Models: 2-4 robots, 3-5 jobs, alternative plans (one or two operations), precedence,
continuity, travel, sometimes energy budgets, deterministic durations. On each:

* CP-SAT's proven optimum equals the exact MDP's optimal value (no energy: the MDP refuses budgets);
* CP-SAT's schedule replayed in the Gym env (robots committed early, mean durations) ends at
  CP-SAT's makespan;
* every dispatching rule's schedule passes ``spdl verify``, with either commit rule;
* the same rule gives the same makespan offline (``spdl.dispatch``) and in the env with every job
  visible (``spdl simulate``'s policies, durations fixed to the mean).
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spdl
from spdl.cpsat import Options, solve
from spdl.gym import AssemblyEnv
from spdl.gym.policies import ReplayPolicy, make_policy
from spdl.gym.simulate import run_episode
from spdl.mdp import MdpOptions, solve_model
from spdl.mdp.build import MdpError
from spdl.scheduling.dispatch import METHODS, DispatchError, dispatch
from spdl.scheduling.verify import verify

FAST = Options(time_limit=20, workers=2, improve_seconds=0.05)
SETTINGS = settings(max_examples=30, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@st.composite
def models(draw, energy: bool = True) -> str:
    n_robots = draw(st.integers(2, 4))
    n_jobs = draw(st.integers(3, 5))
    budgets = energy and draw(st.integers(0, 2)) == 0
    lines = ["operation a, b;"]
    capable: dict[str, list[int]] = {"a": [], "b": []}
    for r in range(n_robots):
        x, y = draw(st.integers(0, 4)), draw(st.integers(0, 4))
        speed = draw(st.sampled_from(["1 m/s", "2 m/s", "0.5 m/s"]))
        abilities = []
        for op in ("a", "b"):
            if op == "a" or draw(st.booleans()):
                use = f", energy({draw(st.integers(1, 3))} J)" if budgets else ""
                abilities.append(f"can {op} = {draw(st.integers(1, 4))} s{use};")
                capable[op].append(r)
        battery = f" energy = {draw(st.integers(6, 20))} J; travel_energy = 1 J/m;" if budgets else ""
        lines.append(f"robot r{r} {{ at = ({x}, {y}); speed = {speed};{battery} {' '.join(abilities)} }}")
    pair_possible = bool(capable["b"]) and len(set(capable["a"]) | set(capable["b"])) >= 2
    all_a = []
    for j in range(n_jobs):
        x, y = draw(st.integers(0, 4)), draw(st.integers(0, 4))
        plans = []
        for _ in range(draw(st.integers(1, 2))):
            if pair_possible and draw(st.booleans()):
                plans.append("{ a, b }")
            else:
                plans.append("{ " + draw(st.sampled_from([o for o in ("a", "b") if capable[o]])) + " }")
        all_a.append(all("a" in p for p in plans))
        body = " ".join(f"plan p{i} {p}" for i, p in enumerate(plans))
        lines.append(f"job j{j} {{ at = ({x}, {y}); {body} }}")
    for a in range(n_jobs):
        for b in range(a + 1, n_jobs):
            if draw(st.integers(0, 3)) == 0:
                lines.append(f"precedence j{a} -> j{b};")
                if all_a[a] and all_a[b] and draw(st.integers(0, 2)) == 0:
                    lines.append(f"continuity j{a} -> j{b} on a;")
    return "\n".join(lines)


def compiled(text: str):
    compilation = spdl.compile_source(text)
    return compilation.model if compilation.ok else None


def env_for(model, commit: str) -> AssemblyEnv:
    return AssemblyEnv(model, jobs="model", durations="mean", query="event", observation="flat",
                       reward="makespan", distances=False, commit=commit)


@SETTINGS
@given(models(energy=False))
def test_cpsat_optimum_is_the_mdp_value_and_replays_exactly(text):
    model = compiled(text)
    if model is None:
        return
    try:
        schedule = solve(model, FAST)
    except spdl.SpdlError:  # infeasible (continuity that cannot be carried): nothing to compare
        return
    assert verify(model, schedule) == []
    assert schedule.objective == schedule.makespan
    if schedule.status != "optimal":
        return
    try:
        _, solution, _ = solve_model(model, MdpOptions(max_states=200_000))
    except MdpError:  # too large for a test, or a dead-end-only model
        solution = None
    if solution is not None:
        assert abs(solution.value() - schedule.makespan) < 1e-9
    episode = run_episode(env_for(model, "early"), ReplayPolicy(schedule), seed=0, keep_schedule=True)
    assert episode.makespan == schedule.makespan
    assert verify(model, episode.schedule) == []


@SETTINGS
@given(models())
def test_every_rule_is_valid_and_the_same_offline_and_in_the_env(text):
    model = compiled(text)
    if model is None:
        return
    for commit in ("idle", "early"):
        for method in METHODS:
            try:
                offline = dispatch(model, method, seed=3, commit=commit)
            except DispatchError:
                continue  # a rule can paint itself into a corner (energy); the env says the same below
            assert verify(model, offline) == [], (method, commit)
            policy = make_policy(method, seed=3)
            episode = run_episode(env_for(model, commit), policy, seed=3, keep_schedule=True)
            assert episode.makespan == offline.makespan, (method, commit)
            assert [(e.job, e.start, e.robots) for e in episode.schedule.jobs] == \
                [(e.job, e.start, e.robots) for e in offline.jobs], (method, commit)


def test_paper_projects_same_rule_same_window_same_makespan():
    """The paper's setup (3 visible jobs of 50, travel): a rule offline and in the env agree exactly."""
    from pathlib import Path

    from spdl.semantics.scenario import sample_project

    base = spdl.load(Path(__file__).resolve().parents[2] / "examples" / "paper_rl.spd")
    for seed in (0, 1):
        project = sample_project(base, seed=seed)
        for method in METHODS:
            offline = dispatch(project, method, seed=seed, window=3)
            env = AssemblyEnv(base, durations="mean", query="event", observation="flat", reward="makespan")
            episode = run_episode(env, make_policy(method, seed=seed), seed=seed, options={"project": project})
            assert episode.makespan == offline.makespan, (seed, method)
            assert verify(project, offline) == []


def test_a_rule_sees_every_option_offline_in_the_env_and_in_execute():
    """Eight robots and a two-robot plan: 56 options per job, the fast robots' last in the enumeration. The
    env once offered the first 32 and `spdl execute` considered 32 (ECT 35 s against `spdl solve -m ect`'s
    23 s); every consumer of a rule now sees every option, and the three agree."""
    from spdl.execution.execute import execute

    robots = "\n".join(f"robot r{i} {{ at = ({(i * 7) % 10}, {(i * 3) % 10}); speed = 1 m/s; "
                       f"can a = {10 - i} s; can b = {3 + i} s; }}" for i in range(8))
    jobs = "\n".join(f"job j{j} {{ at = ({(j * 5) % 10}, {(j * 4) % 10}); plan {{ a, b }} }}" for j in range(10))
    model = spdl.loads("operation a, b;\n" + robots + "\n" + jobs)
    env = env_for(model, "idle")
    assert env.options_per_slot == 56 and not env.options_capped
    for method in METHODS:
        offline = dispatch(model, method, seed=3)
        episode = run_episode(env_for(model, "idle"), make_policy(method, seed=3), seed=3)
        (executed,) = execute(model, [method], 1, seed=3)
        assert episode.makespan == offline.makespan, method
        if method != "random":  # execute draws its own seed per episode
            assert executed.makespans == [offline.makespan], method
    assert dispatch(model, "ect").makespan == 23
