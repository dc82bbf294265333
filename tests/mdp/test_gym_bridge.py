"""The MDP's optimal policy acting in the Gym env (spdl.mdp.gym_bridge; docs/backends/mdp.md, "The Gym bridge").

* deterministic models: the policy's makespan in the env is exactly the MDP's value;
* stochastic models: the mean makespan of seeded episodes lies in the 99 % interval
  (mean ± 2.58 s / √N) of the MDP's value, in both query modes, and the policy is no worse
  than greedy and ECT beyond noise;
* what differs between the two semantics (per-piece rounding, the event query) is exactly
  what the bridge corrects;
* envs the MDP cannot express are refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import spdl  # noqa: E402
from spdl.gym import AssemblyEnv  # noqa: E402
from spdl.gym.policies import make_policy  # noqa: E402
from spdl.gym.simulate import run_episode  # noqa: E402
from spdl.mdp import MdpOptions, solve_model  # noqa: E402
from spdl.mdp.gym_bridge import (  # noqa: E402
    BridgeError,
    MdpEnvPolicy,
    bridge_for,
    describe,
    event_query_mdp,
    mdp_policy_for,
)
from spdl.mdp.policy import encode  # noqa: E402
from spdl.semantics.durations import rounded_law  # noqa: E402
from spdl.semantics.snapshot import InProgress, Snapshot, apply_snapshot  # noqa: E402
from tests.mdp.conftest import ROOT, STOCHASTIC, mdp_of  # noqa: E402

Z99 = 2.58

#: the paper's Figure 1 with constant durations: travel, carrying, continuity, a two-robot job
BLOCK_AND_POST = """
model bp { unit time = s; unit distance = m; metric = euclidean; }
operation grasp, weld;
point storage { at = (0, 0); } point build { at = (10, 0); }
component block { start = storage; goal = build; }
component post { start = storage; goal = build; }
joint seam { at = build; joins = [block, post]; }
robot gripper { at = storage; speed = 1 m/s; can grasp = 4 s; can weld = 12 s; }
robot welder { at = build; speed = 0.5 m/s; can grasp = 6 s; can weld = 5 s; }
job move_block { move = block; plan { grasp } }
job move_post { move = post; plan { grasp } }
job weld_post { affix = seam; plan { grasp, weld } }
precedence move_block -> move_post -> weld_post;
precedence move_block -> weld_post;
continuity move_post -> weld_post on grasp;
"""

#: a tick of 2 s and durations that are not whole ticks, a release, a robot down, a certain minor
#: failure (the env rounds duration + delay once), alternative plans, precedence, travel
EDGES = """
model edges { unit time = s; unit distance = m; tick = 2 s; }
operation a, b;
robot r1 { at = (0, 0); speed = 1 m/s; can a = 3 s; can b = 5 s; }
robot r2 { at = (4, 0); speed = 2 m/s; can a = 1.4 s, minor(1, 1.4 s); can b = 2 s; }
robot r3 { at = (0, 0); can a = 1 s; }
job w { at = (4, 0); plan { b } }
job x { at = (3, 0); plan { a } }
job y { at = (0, 0); release = 7 s; plan { a } plan { b } }
job z { at = (4, 0); plan { a, b } }
precedence x -> z;
state { r3.down = true; }
"""

#: tables in whole seconds (tick 1 s): the env's and the MDP's durations coincide; no travel
TABLES = """
model tables { unit time = s; }
operation work, weld;
robot a { can work = {2: 0.5, 6: 0.5} s; can weld = 3 s; }
robot b { can work = {3: 0.7, 4: 0.3} s, minor(0.3, {1: 0.5, 2: 0.5} s); can weld = {2: 0.6, 5: 0.4} s; }
job j1 { plan { work } }
job j2 { plan { work } }
job j3 { plan { weld } }
precedence j1 -> j3;
"""

#: integral travel (manhattan, 1 m/s), a move job carrying its part, a two-robot plan, alternative
#: plans, a minor and a major failure, precedence
TRAVEL = """
model travel { unit time = s; unit distance = m; metric = manhattan; }
operation grasp, weld;
point a { at = (0, 0); } point b { at = (2, 0); } point c { at = (2, 1); }
component part { start = a; goal = b; }
robot r1 { at = a; speed = 1 m/s; can grasp = {2: 0.6, 4: 0.4} s; can weld = {3: 0.5, 4: 0.5} s, major(0.2); }
robot r2 { at = b; speed = 1 m/s; can grasp = {1: 0.5, 3: 0.5} s, minor(0.25, 2 s); can weld = 5 s; }
job j1 { move = part; plan { grasp } }
job j2 { at = b; plan { weld } }
job j3 { at = c; plan { grasp, weld } }
job j4 { at = b; plan { grasp } plan { weld } }
precedence j1 -> j3; precedence j2 -> j3;
"""

#: `fix` is fast with `a`, which is busy for 1 or 10 s: worth waiting one tick to see which (queried
#: every tick: 6 s; queried only when a robot becomes free the policy cannot look at tick 1: 6.5 s)
SPECIALIST = """
model specialist { unit time = s; }
operation work, fix;
robot a { can work = {1: 0.5, 10: 0.5} s; can fix = 1 s; }
robot b { can fix = 5 s; }
job A { plan { work } }
job B { plan { fix } }
"""

#: tables whose values are not whole ticks, and a major failure of a 1.4 s operation: the env
#: rounds the sampled sum, the MDP's own discretisation rounds each piece
HALVES = """
model halves { unit time = s; }
operation work, fix;
robot a { can work = {1.5: 0.5, 2.5: 0.5} s, minor(0.5, 0.5 s); }
robot b { can fix = 1.4 s, major(0.5); }
job j1 { plan { work } }
job j2 { plan { fix } }
"""

#: a job stream of deterministic templates at random cells, robots travelling
STREAM = """
model stream { unit time = s; unit distance = m; metric = manhattan; }
operation pick, place;
robot r1 { at = (0, 0); speed = 1 m/s; can pick = 1 s; can place = 4 s; }
robot r2 { at = (3, 3); speed = 1 m/s; can pick = 3 s; can place = 2 s; }
template picking { plan { pick } }
template placing { plan { place } }
scenario s { jobs = 3; mix = {picking: 1, placing: 1}; region = grid(4, 4); visible = 3; seed = 1; travel = true; }
"""


def make_env(model, query="step", **kwargs):
    model = spdl.loads(model) if isinstance(model, str) else model
    kwargs.setdefault("jobs", "model")
    return AssemblyEnv(model, query=query, distances=False, observation="flat", reward="makespan", **kwargs)


def makespans(env, policy, episodes: int, seed: int = 0) -> np.ndarray:
    out = []
    for e in range(episodes):
        episode = run_episode(env, policy, seed=seed + e)
        assert episode.makespan is not None
        out.append(episode.makespan)
    return np.asarray(out, dtype=float)


def half_width(a: np.ndarray) -> float:
    return Z99 * float(a.std(ddof=1)) / math.sqrt(len(a))


# ------------------------------------------------------------- deterministic
def edges_model():
    return apply_snapshot(spdl.loads(EDGES), Snapshot(in_progress=[InProgress(job="w", robots=["r2"], until=5)]))


@pytest.mark.parametrize("query", ["step", "event"])
@pytest.mark.parametrize("name", ["block_and_post", "block_and_post mean", "block_and_post p90", "edges"])
def test_deterministic_models_give_exactly_the_mdp_value(name, query):
    if name == "block_and_post":
        env = make_env(BLOCK_AND_POST, query)
    elif name == "edges":
        env = make_env(edges_model(), query)
    else:  # the example's stochastic durations, fixed by the env to a statistic
        env = make_env(spdl.load(ROOT / "examples" / "block_and_post.spd"), query, durations=name.split()[1])
    policy = MdpEnvPolicy()
    episode = run_episode(env, policy, seed=0, keep_schedule=True)
    assert policy.bridge.exact
    assert episode.makespan == pytest.approx(policy.value, abs=1e-9)
    assert policy.bridge.value == pytest.approx(policy.bridge.mdp_value, abs=1e-9)  # no gain from looking between events
    if name == "block_and_post":
        # the same value as CP-SAT's semantics and the `spdl mdp --commit ready` of the same model
        assert policy.value == pytest.approx(mdp_of(BLOCK_AND_POST, commit="ready")[1].value(), abs=1e-9)
        assert policy.value == 43.0
        assert episode.schedule.status == "simulated"


def test_the_env_rounds_a_certain_delay_with_the_duration():
    # 1.4 s plus a certain 1.4 s delay: the env (Timing) takes round(2.8) = 3 ticks, the MDP's own
    # discretisation round(1.4) + round(1.4) = 2; the bridge gives the MDP the env's ticks
    env = make_env("operation a; robot r { can a = 1.4 s, minor(1, 1.4 s); } job j { plan { a } }")
    exact, own = bridge_for(env), bridge_for(env, durations="mdp")
    assert exact.exact and not own.exact
    assert (exact.value, own.value) == (3.0, 2.0)
    assert run_episode(env, MdpEnvPolicy(), seed=0).makespan == 3.0


# ---------------------------------------------------------------- stochastic
@pytest.mark.parametrize(("name", "text", "query", "episodes"), [
    ("tables", TABLES, "step", 1500),
    ("travel", TRAVEL, "step", 1500),
    ("travel", TRAVEL, "event", 1000),
    ("specialist", SPECIALIST, "step", 1500),
    ("specialist", SPECIALIST, "event", 1500),
])
def test_mean_makespan_covers_the_mdp_value(name, text, query, episodes):
    env = make_env(text, query)
    policy = MdpEnvPolicy()
    spans = makespans(env, policy, episodes, seed=1000)
    assert policy.bridge.exact, policy.bridge.notes
    half = half_width(spans)
    assert abs(spans.mean() - policy.value) <= half, (spans.mean(), half, policy.value)


def test_the_event_query_is_its_own_mdp():
    # queried every tick the policy starts A with `a`, waits one tick, then fixes B with whichever
    # robot suits: 0.5 · 2 + 0.5 · 10 = 6; queried only when a robot becomes free it cannot look at
    # tick 1: B with `a` first, then A, 0.5 · 2 + 0.5 · 11 = 6.5 (B with `b` at once: 7.5)
    step = bridge_for(make_env(SPECIALIST, "step"))
    event = bridge_for(make_env(SPECIALIST, "event"))
    assert step.value == pytest.approx(6.0, abs=1e-9)
    assert event.value == pytest.approx(6.5, abs=1e-9)
    assert event.mdp_value == pytest.approx(6.0, abs=1e-9)
    # the derived MDP: every state once where the policy may act, the quiet ones again
    derived = event.acting.mdp
    assert derived.n_states > step.mdp.n_states and derived.states[:step.mdp.n_states] == step.mdp.states
    assert all(s[0] == "N" for s in derived.states[step.mdp.n_states:])
    assert event_query_mdp(step.mdp).n_states == derived.n_states


@pytest.mark.parametrize(("text", "query", "better"), [(TRAVEL, "step", ("greedy",)), (SPECIALIST, "step", ())])
def test_the_mdp_policy_is_no_worse_than_greedy_and_ect(text, query, better):
    env = make_env(text, query)
    n = 1000
    mdp = makespans(env, MdpEnvPolicy(), n, seed=5000)
    for name in ("greedy", "ect"):
        other = makespans(env, make_policy(name), n, seed=5000)
        noise = Z99 * math.sqrt(mdp.var(ddof=1) / n + other.var(ddof=1) / n)
        assert mdp.mean() <= other.mean() + noise, name
        if name in better:  # on TRAVEL: 12.44 against 14.70 (ECT: 12.90)
            assert mdp.mean() + noise < other.mean(), name


# ----------------------------------------------------------- the semantics gap
def test_the_env_law_of_rounded_durations():
    model = spdl.loads(HALVES)
    work, fix = (r.abilities[0] for r in model.robots)
    # 1.5 / 2.5, plus 0.5 half the time: sums 1.5, 2.5, 2.0, 3.0 round (half to even) to 2, 2, 2, 3
    assert rounded_law(work, 1.0) == ([2, 3], [0.75, 0.25])
    # n attempts of 1.4 s: round(1.4 n) = 1, 3, 4, 6, 7, ... with probability 2^-n
    ticks, probs = rounded_law(fix, 1.0)
    assert ticks[:5] == [1, 3, 4, 6, 7] and probs[:3] == [0.5, 0.25, 0.125]
    assert sum(probs) == pytest.approx(1.0)


def test_per_piece_rounding_is_corrected():
    env = make_env(HALVES, "step")
    exact = MdpEnvPolicy()
    spans = makespans(env, exact, 2000, seed=77)
    own = bridge_for(env, durations="mdp")
    # the MDP's own discretisation: j1 lasts 2 ticks, j2 one tick per attempt: E[max(2, N)] = 2.5
    assert own.value == pytest.approx(2.5, abs=1e-6) and not own.exact
    assert exact.bridge.exact
    assert abs(spans.mean() - exact.value) <= half_width(spans)
    assert abs(spans.mean() - own.value) > 5 * half_width(spans)
    # acting on the MDP's own durations, the bridge finds an env state that MDP never reaches
    with pytest.raises(BridgeError, match="not in the MDP"):
        makespans(env, MdpEnvPolicy(durations="mdp"), 20)


def test_continuous_distributions_are_flagged():
    bridge = bridge_for(make_env(STOCHASTIC))
    assert not bridge.exact
    assert any("continuous" in note for note in bridge.notes)


# --------------------------------------------------------------- the plumbing
def test_the_description_is_the_mdps():
    # with advance="tick" every state of the env is a state of the MDP: the env's description of
    # itself equals the MDP's, tick by tick (travel, a busy robot, a release, committed jobs)
    env = make_env(edges_model())
    policy = MdpEnvPolicy(options=MdpOptions(commit="ready", advance="tick"))
    env.reset(seed=3)
    policy.reset(env)
    mdp = policy.bridge.mdp
    seen = set()
    while True:
        description = describe(env)
        s = mdp.index(encode(mdp.problem, description))
        assert s is not None
        assert description == mdp.describe(s)
        seen.update(d["status"] for d in description.get("jobs", {}).values())
        seen.update(d["status"] for d in description.get("robots", {}).values())
        _, _, terminated, _, info = env.step(policy(env))
        if terminated:
            break
    assert {"waiting", "committed", "running", "done", "busy", "unavailable", "idle"} <= seen
    assert info["makespan"] == pytest.approx(policy.value)


def test_descriptions_round_trip_without_locations():
    # robots busy on jobs without a location stand at the `None` location: `after: None`
    mdp, _, _ = mdp_of(TABLES, commit="ready")
    for s in range(mdp.n_states):
        assert encode(mdp.problem, mdp.describe(s)) == mdp.states[s]


def test_a_solved_policy_can_be_given():
    _, solution, policy = solve_model(spdl.loads(TABLES), MdpOptions(commit="ready", progress=False))
    env = make_env(TABLES, "event")
    bridge = mdp_policy_for(env, policy)
    assert bridge.bridge.mdp is policy.mdp
    assert bridge.bridge.mdp_value == pytest.approx(solution.value())
    spans = makespans(env, bridge, 300)
    assert abs(spans.mean() - bridge.value) <= half_width(spans) * 1.5


def test_a_scenario_gets_an_mdp_per_project():
    env = make_env(STREAM, "event", jobs="scenario")
    policy = MdpEnvPolicy(cache=2)
    values = set()
    for e in range(6):
        episode = run_episode(env, policy, seed=e)
        assert episode.makespan == pytest.approx(policy.value)
        values.add(policy.value)
    assert len(values) > 1 and len(policy._cache) == 2


# ----------------------------------------------------------------- refusals
def test_a_visible_window_smaller_than_the_stream_is_refused():
    env = make_env(STREAM, jobs="scenario", visible=2)
    with pytest.raises(BridgeError, match=r"shows 2 visible job\(s\) but up to 3 .*visible=3"):
        run_episode(env, MdpEnvPolicy(), seed=0)
    paper = AssemblyEnv(ROOT / "examples" / "paper_rl.spd")  # 50 jobs, 3 visible: refused before building
    paper.reset(seed=0)
    with pytest.raises(BridgeError, match="up to 50"):
        bridge_for(paper)


def test_the_window_needs_only_the_jobs_that_can_be_ready_at_once():
    chain = TABLES.replace("precedence j1 -> j3;", "precedence j1 -> j2 -> j3;")
    episode = run_episode(make_env(chain, visible=1), policy := MdpEnvPolicy(), seed=0)
    assert episode.makespan is not None and policy.value > 0
    with pytest.raises(BridgeError, match="up to 2"):
        bridge_for(make_env(TABLES, visible=1))


def test_options_beyond_the_action_space_are_refused():
    with pytest.warns(UserWarning):
        env = make_env(TABLES, max_options=1)
    with pytest.raises(BridgeError, match="max_options=2"):
        bridge_for(env)


def test_other_semantics_are_refused():
    env = make_env(TRAVEL)
    with pytest.raises(BridgeError, match='commit="ready"'):
        bridge_for(env, options=MdpOptions(commit="early"))
    with pytest.raises(BridgeError, match="restarts"):
        bridge_for(env, options=MdpOptions(commit="ready", restarts="loop"))
    _, _, early = solve_model(spdl.loads(TRAVEL), MdpOptions(progress=False))
    with pytest.raises(BridgeError, match='commit="ready"'):
        bridge_for(env, early)
    _, _, other = solve_model(spdl.loads(TABLES), MdpOptions(commit="ready", progress=False))
    with pytest.raises(BridgeError, match="jobs"):
        bridge_for(env, other)
    energy = TABLES.replace("robot a {", "robot a { energy = 10 J;").replace("model tables { unit time = s; }",
                                                                           "model tables { unit time = s; unit energy = J; }")
    with pytest.raises(BridgeError, match="energy"):
        bridge_for(make_env(energy))


def test_a_continuity_into_a_repeated_operation_is_refused():
    # the env reserves r1 for `b`'s grasp and then keeps r2 from b's second grasp: it deadlocks
    text = """operation grasp; robot r1 { can grasp = 2 s; } robot r2 { can grasp = 3 s; }
              job a { plan { grasp } } job b { plan { grasp, grasp } } precedence a -> b;
              continuity a -> b on grasp;"""
    assert run_episode(make_env(text), make_policy("greedy"), seed=0).deadlock
    with pytest.raises(BridgeError, match="more than once"):
        bridge_for(make_env(text))
