"""One agent per robot (``AssemblyParallelEnv``): PettingZoo's API test, the same episodes as the single-agent env
for the same decisions (makespan, rewards, the single-agent steps themselves), masks inside the single-agent mask,
the conflict rule, and reproducible resets."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import spdl
from spdl.gym import AssemblyEnv, ECTPolicy
from spdl.semantics.scenario import sample_project

from .conftest import EXAMPLES, ROOT

pytest.importorskip("pettingzoo", reason="the multi-agent env needs PettingZoo: pip install 'spdl[marl]'")

from pettingzoo.test import parallel_api_test  # noqa: E402

from spdl.gym.multi_agent import AssemblyParallelEnv  # noqa: E402

BLOCK = EXAMPLES / "block_and_post.spd"
PAPER = EXAMPLES / "paper_rl.spd"

#: one job of a two-robot plan: one robot holds, the other welds
PAIR = """
model pair { unit time = s; unit distance = m; }
operation hold, weld;
robot a { at = (0, 0); speed = 1 m/s; can hold = 2 s; can weld = 3 s; }
robot b { at = (0, 0); speed = 1 m/s; can hold = 2 s; can weld = 3 s; }
job seam { at = (0, 0); plan { hold, weld } }
"""


@pytest.fixture(scope="module")
def paper():
    return spdl.load(PAPER)


@pytest.fixture(scope="module")
def block():
    return spdl.load(BLOCK)


def _random_joint(penv, obs, rng):
    """Every agent a uniformly random action of its own mask (conflicts are frequent)."""
    return {name: int(rng.choice(np.flatnonzero(obs[name]["action_mask"]))) for name in penv.agents}


def _play(penv, choose, seed, options=None, check=None):
    """One episode: (team rewards, every step's infos)."""
    obs, infos = penv.reset(seed=seed, options=options)
    rewards, steps = [], []
    for _ in range(5000):  # (a bound: a test that goes wrong fails rather than hangs)
        if not penv.agents:
            break
        if check is not None:
            check(penv, obs)
        obs, rew, term, trunc, infos = penv.step(choose(penv, obs))
        first = next(iter(infos.values()))
        rewards.append(first["team_reward"])
        steps.append(infos)
    return rewards, steps


def _replay_single(model, actions, seed, options=None, **kwargs):
    """The single-agent env driven by ``actions``: (rewards, makespan, schedule)."""
    env = AssemblyEnv(model, **kwargs)
    env.reset(seed=seed, options=options)
    rewards, info = [], {}
    for a in actions:
        _, r, terminated, truncated, info = env.step(a)
        rewards.append(r)
        if terminated or truncated:
            break
    return rewards, info.get("makespan"), info.get("schedule")


def _jobs(schedule):
    return [(e.job, e.start, e.end, tuple(e.robots)) for e in schedule.jobs]


# ---------------------------------------------------------------------------------------------- PettingZoo's test
@pytest.mark.parametrize("query", ["step", "event"])
@pytest.mark.parametrize("observation", ["dict", "flat"])
def test_pettingzoo_parallel_api_test_passes_on_block_and_post(block, query, observation):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the test warns where an agent misses an entry: none may
        parallel_api_test(AssemblyParallelEnv(block, query=query, observation=observation), num_cycles=400)


@pytest.mark.parametrize("query", ["step", "event"])
def test_pettingzoo_parallel_api_test_passes_on_the_papers_scenario(paper, query):
    env = AssemblyParallelEnv(paper, query=query, reward="expanded")
    assert env.env.jobs_source == "scenario"  # a project sampled at every reset
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=1000)


def test_observations_are_in_their_spaces_and_agents_are_the_robots(paper):
    penv = AssemblyParallelEnv(paper, query="event")
    assert penv.possible_agents == ["manipulator", "jigging_robot", "walker"]
    obs, infos = penv.reset(seed=3, options={"project": sample_project(paper, seed=11)})
    assert penv.env.sim.n == 50 and penv.agents == penv.possible_agents
    for name in penv.agents:
        assert penv.observation_space(name).contains(obs[name])
        assert obs[name]["observation"]["agent"].tolist() == [float(n == name) for n in penv.agents]
        assert penv.action_space(name).n == penv.env.n_actions == 3 * 3 + 1
    flat = AssemblyParallelEnv(paper, observation="flat")
    obs, _ = flat.reset(seed=0)
    size = flat.env.observation_space.shape[0]
    for r, name in enumerate(flat.agents):
        assert flat.observation_space(name).contains(obs[name])
        np.testing.assert_array_equal(obs[name]["observation"][:size], flat.state())
        assert obs[name]["observation"][size:].tolist() == [float(q == r) for q in range(3)]


# ---------------------------------------------------------------------------------------------- the same episodes
def _ect_decisions(model, seed, options=None, **kwargs):
    """ECT in the single-agent env: its actions, and per action the (job, option) it assigns (None: wait)."""
    env = AssemblyEnv(model, **kwargs)
    env.reset(seed=seed, options=options)
    policy = ECTPolicy()
    policy.reset(env, seed)
    actions, decisions, rewards, info = [], [], [], {}
    while True:
        a = policy(env)
        decoded = env.decode(a)
        decisions.append(None if decoded is None else (env.sim.visible[decoded[0]], decoded[1]))
        actions.append(a)
        _, r, terminated, truncated, info = env.step(a)
        rewards.append(r)
        if terminated or truncated:
            return actions, decisions, rewards, info


def _joint_from(decisions):
    """A joint policy playing the single-agent decisions in order: per joint step, the longest run of the next
    assignments whose jobs are visible, on robots not yet used, in agent order (the order the env carries
    them out in), every robot of an option choosing it; a single-agent wait is a joint wait."""
    at = [0]

    def choose(penv, obs):
        sim = penv.env.sim
        K = penv.env.options_per_slot
        joint = dict.fromkeys(penv.agents, penv.wait_action)
        used, last = set(), -1
        while at[0] < len(decisions) and decisions[at[0]] is not None:
            j, k = decisions[at[0]]
            option = sim.jobs[j].options[k]
            if not option.robots:  # a job without robots: the env starts it as soon as it may, so it has
                assert sim.assigned[j] is not None
                at[0] += 1
                continue
            if j not in sim.visible or used & set(option.robots) or min(option.robots) <= last:
                break
            a = sim.visible.index(j) * K + k
            if not all(obs[penv.possible_agents[r]]["action_mask"][a] for r in option.robots):
                break  # the single-agent env made it later (event queries: it ran the clock in between)
            for r in option.robots:
                joint[penv.possible_agents[r]] = a
            used |= set(option.robots)
            last = min(option.robots)
            at[0] += 1
        if not used and at[0] < len(decisions):
            at[0] += 1  # the single-agent wait
        return joint

    return choose


ECT_CASES = [
    *[("paper_rl", query, "idle", seed) for query in ("step", "event") for seed in (0, 1, 2)],
    # a two-robot plan (both robots choose it), continuity, precedence, sampled durations with failures
    *[("block_and_post", query, "idle", seed) for query in ("step", "event") for seed in (0, 1, 2)],
    # jobs without robots (the env starts them), a battery and a charger, windows, resources, a two-robot plan
    *[("outpost", query, "idle", seed) for query in ("step", "event") for seed in (0, 1)],
    ("paper_rl", "event", "early", 0), ("block_and_post", "event", "early", 0),
]


@pytest.mark.parametrize("name,query,commit,seed", ECT_CASES)
def test_ects_decisions_give_the_same_episode_in_both_envs(name, query, commit, seed):
    model = spdl.load(EXAMPLES / f"{name}.spd")
    kwargs = {"query": query, "commit": commit, "reward": "expanded" if seed % 2 else "base"}
    options = {"project": sample_project(model, seed=100 + seed)} if model.scenarios else None
    actions, decisions, rewards, info = _ect_decisions(model, seed, options, **kwargs)
    assert info.get("makespan") is not None
    penv = AssemblyParallelEnv(model, **kwargs)
    team, steps = _play(penv, _joint_from(decisions), seed, options)
    last = next(iter(steps[-1].values()))
    assert penv.actions == actions  # the very same single-agent steps
    assert last["makespan"] == info["makespan"]
    assert sum(team) == pytest.approx(sum(rewards))
    assert _jobs(last["schedule"]) == _jobs(info["schedule"])
    assert len(steps) <= len(actions)
    if name == "paper_rl":
        assert len(steps) < len(actions)  # robots deciding at one tick share a joint step
    assert not any(i["dropped"] or i["invalid_action"] or i["invalid_wait"] for s in steps for i in s.values())
    if name == "block_and_post":
        assert any(len(e.robots) == 2 for e in last["schedule"].jobs)


@pytest.mark.parametrize("model_name,query", [("paper", "step"), ("paper", "event"), ("block", "event")])
def test_random_joint_actions_replay_in_the_single_agent_env(request, model_name, query):
    """Whatever the agents do (conflicts included), its single-agent steps give the same rewards and makespan."""
    model = request.getfixturevalue(model_name)
    kwargs = {"query": query, "reward": "expanded"}
    dropped = 0
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        penv = AssemblyParallelEnv(model, **kwargs)
        team, steps = _play(penv, lambda p, o, rng=rng: _random_joint(p, o, rng), seed)
        single, makespan, schedule = _replay_single(model, penv.actions, seed, **kwargs)
        last = next(iter(steps[-1].values()))
        assert sum(team) == pytest.approx(sum(single)) and last["makespan"] == makespan
        assert _jobs(last["schedule"]) == _jobs(schedule)
        assert all(next(iter(s.values()))["actions"] for s in steps)  # every joint step did something
        dropped += sum(i["dropped"] for s in steps for i in s.values())
    assert dropped > 0  # the conflict rule was exercised


# ---------------------------------------------------------------------------------------------- masks
def _check_masks(penv, obs):
    """Each agent's assignments are single-agent valid options it is in, together every robot option."""
    env, sim = penv.env, penv.env.sim
    single = env.action_masks()
    K, wait = env.options_per_slot, penv.wait_action
    union = np.zeros(wait, dtype=bool)
    for r, name in enumerate(penv.possible_agents):
        mask = obs[name]["action_mask"].astype(bool)
        assert mask.any()
        assert not (mask[:wait] & ~single[:wait]).any()
        for a in np.flatnonzero(mask[:wait]):
            assert r in sim.jobs[sim.visible[a // K]].options[a % K].robots
        assert mask[wait]  # a robot may always pass (the env waits only when no assignment is carried out)
        union |= mask[:wait]
    # every robot option is some robot's (the env has started the jobs without robots it may)
    np.testing.assert_array_equal(union, single[:wait])


@pytest.mark.parametrize("name,query", [("paper_rl", "event"), ("block_and_post", "step"),
                                        ("block_and_post", "event"), ("outpost", "event")])
def test_masks_allow_only_what_the_single_agent_mask_allows(name, query):
    model = spdl.load(EXAMPLES / f"{name}.spd")
    rng = np.random.default_rng(5)
    penv = AssemblyParallelEnv(model, query=query)
    for seed in (0, 1):
        _play(penv, lambda p, o: _random_joint(p, o, rng), seed, check=_check_masks)


# ---------------------------------------------------------------------------------------------- the conflict rule
def test_two_robots_choosing_one_job_the_first_in_agent_order_gets_it(tiny):
    penv = AssemblyParallelEnv(tiny, durations="mean", query="step", reward="makespan")
    obs, _ = penv.reset(seed=0)
    K = penv.env.options_per_slot
    sim = penv.env.sim
    j1 = sim.visible.index(0)
    by_robot = {sim.jobs[0].options[k].robots: k for k in range(len(sim.jobs[0].options))}
    joint = {"a": j1 * K + by_robot[(0,)], "b": j1 * K + by_robot[(1,)]}
    obs, rew, _, _, infos = penv.step(joint)
    assert infos["a"]["taken"] and infos["b"]["dropped"] and not infos["b"]["taken"]
    assert infos["a"]["assigned"] == ["j1"] and sim.now == 0 and rew == {"a": 0.0, "b": 0.0}  # no time passed
    assert sim.assigned[0].option.robots == (0,)
    assert penv.acting() == ["b"]  # asked again at once, with j2 now
    assert not obs["a"]["action_mask"][: penv.wait_action].any()


def test_a_two_robot_option_is_carried_out_only_when_both_robots_choose_it():
    penv = AssemblyParallelEnv(PAIR, durations="mean", query="step", reward="makespan")
    obs, _ = penv.reset(seed=0)
    both = int(np.flatnonzero(obs["a"]["action_mask"][: penv.wait_action])[0])
    assert obs["b"]["action_mask"][both]  # the option has both robots
    obs, rew, _, _, infos = penv.step({"a": both, "b": penv.wait_action})
    assert infos["a"]["dropped"] and infos["a"]["actions"] == [penv.wait_action]  # nothing agreed: a joint wait
    assert penv.env.sim.now == 1 and rew == {"a": -1.0, "b": -1.0}
    obs, rew, terminated, _, infos = penv.step({"a": both, "b": both})
    assert infos["a"]["taken"] and infos["b"]["taken"] and infos["a"]["assigned"] == ["seam"]


def test_a_masked_out_action_is_a_wait_and_costs_that_agent_the_penalty(tiny):
    penv = AssemblyParallelEnv(tiny, durations="mean", query="step", reward="makespan", invalid_action_penalty=0.5)
    obs, _ = penv.reset(seed=0)
    bad = int(np.flatnonzero(obs["b"]["action_mask"] == 0)[0])
    _, rew, _, _, infos = penv.step({"a": penv.wait_action, "b": bad})
    assert infos["b"]["invalid_action"] and not infos["a"]["invalid_action"]
    assert rew == {"a": -1.0, "b": -1.5} and infos["a"]["actions"] == [penv.wait_action]


def test_nobody_assigning_while_nothing_runs_is_the_single_agent_envs_invalid_wait(tiny):
    """Event queries with nothing running: the single-agent env has no wait to offer; a robot may still pass, and
    if every robot does, the team gets what that env gives an invalid wait (the penalty and one tick)."""
    penv = AssemblyParallelEnv(tiny, durations="mean", query="event", reward="makespan")
    obs, _ = penv.reset(seed=0)
    assert not penv.env.action_masks()[penv.wait_action] and obs["a"]["action_mask"][penv.wait_action]
    _, rew, _, _, infos = penv.step(dict.fromkeys(penv.agents, penv.wait_action))
    assert infos["a"]["invalid_wait"] and not infos["a"]["invalid_action"] and penv.env.sim.now == 1
    assert rew == {"a": -1.0 - 1.0, "b": -1.0 - 1.0}


def test_a_job_without_robots_is_started_by_the_env():
    model = spdl.loads("""
    model m { unit time = s; }
    operation work;
    robot a { can work = 4 s; }
    job j1 { plan { work } }
    job dry { duration = 2 s; }
    precedence j1 -> dry;
    """)
    penv = AssemblyParallelEnv(model, durations="mean", query="event")
    obs, _ = penv.reset(seed=0)
    _, _, terminated, _, infos = penv.step({"a": int(np.flatnonzero(obs["a"]["action_mask"])[0])})
    assert infos["a"]["assigned"] == ["j1", "dry"] and terminated["a"] and infos["a"]["makespan"] == 6
    assert penv.agents == []


# ---------------------------------------------------------------------------------------------- resets
def test_a_reset_with_the_same_seed_reproduces_the_episode(paper):
    penv = AssemblyParallelEnv(paper, query="event", reward="expanded")

    def episode():
        rng = np.random.default_rng(7)
        seen = []

        def choose(p, obs):
            seen.append({n: obs[n]["observation"]["queue"].copy() for n in p.agents})
            return _random_joint(p, obs, rng)

        team, steps = _play(penv, choose, seed=42)
        return team, seen, next(iter(steps[-1].values()))["makespan"], list(penv.actions)

    first, second = episode(), episode()  # the same env, reset with the same seed
    assert first[0] == second[0] and first[2] == second[2] and first[3] == second[3]
    assert all(np.array_equal(a[n], b[n]) for a, b in zip(first[1], second[1], strict=True) for n in a)
    assert penv.reset(seed=1)[0]["walker"]["observation"]["queue"].tolist() != \
        penv.reset(seed=2)[0]["walker"]["observation"]["queue"].tolist()


def test_importing_spdl_gym_does_not_import_pettingzoo():
    code = ("import sys, spdl, spdl.gym; assert 'pettingzoo' not in sys.modules; "
            "from spdl.gym import AssemblyParallelEnv; assert 'pettingzoo' in sys.modules; "
            "print(AssemblyParallelEnv.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "spdl.gym.multi_agent"


def test_both_robots_start_in_one_joint_step_and_the_return_is_the_single_agent_one(tiny):
    """Both robots take a job at t = 0 in one joint step (the single-agent env needs two steps for it)."""
    penv = AssemblyParallelEnv(tiny, durations="mean", query="event", reward="base")
    penv.reset(seed=0)
    K = penv.env.options_per_slot
    sim = penv.env.sim

    def own(j: int, r: int) -> int:
        return sim.visible.index(j) * K + next(k for k, o in enumerate(sim.jobs[j].options) if o.robots == (r,))

    _, ret, terminated, _, infos = penv.step({"a": own(0, 0), "b": own(1, 1)})
    assert infos["a"]["assigned"] == ["j1", "j2"] and len(infos["a"]["actions"]) == 2
    # nothing is left to assign: the single-agent env ran the clock to the end (event queries)
    assert terminated == {"a": True, "b": True} and infos["a"]["completed"] == ["j1", "j2"] and penv.agents == []
    single, makespan, _ = _replay_single(tiny, penv.actions, 0, durations="mean", query="event", reward="base")
    assert len(single) == 2 and infos["a"]["makespan"] == makespan == 7
    assert ret["a"] == ret["b"] == pytest.approx(sum(single)) == -(2 + 7)  # eq. 5: each job's time in the queue
