"""examples/rl: the rollout planner's model of the env, and its committed results (and the policy distilled
from it) re-evaluated exactly."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from .conftest import EXAMPLES

RL = EXAMPLES / "rl"
sys.path.insert(0, str(RL))

RUNS = RL / "results" / "runs"


def test_fastsim_reproduces_the_envs_ect():
    import rollout

    # the rollouts' model of the env: ECT played on it with the true jobs ends where the env's ECT ends
    assert rollout.check([0, 1, 2, 3])


def test_fastsim_transitions_follow_the_env():
    import projects
    import rollout
    import train

    env = rollout._env()
    index = {t.name: i for i, t in enumerate(env._templates)}
    jobs = projects.project_jobs(5)
    env.reset(seed=0, options={"project": train.test_project(5, True)})
    rng = np.random.default_rng(0)
    K = env.options_per_slot
    steps = 0
    while True:
        sim = env.sim
        future = [(index[t], (x, y)) for t, x, y in jobs[sim.n_assigned + len(sim.visible):]]
        model = rollout.FastSim.from_env(env, future)
        valid = np.flatnonzero(env.action_masks())
        assert [(a // K, a % K) if a != env.wait_action else None for a in valid] == model.actions()
        a = int(rng.choice(valid))  # a random valid action, waits included
        model.apply(None if a == env.wait_action else divmod(a, K))
        _, _, terminated, _, info = env.step(a)
        steps += 1
        if terminated:
            assert model.end == info["makespan"] and not model.queue
            break
        sim = env.sim
        now = rollout.FastSim.from_env(env, [(index[t], (x, y)) for t, x, y in jobs[sim.n_assigned + len(sim.visible):]])
        assert (model.now, model.free, model.loc, [q[:2] for q in model.queue]) == \
            (now.now, now.free, now.loc, [q[:2] for q in now.queue])
    assert steps >= 50


def test_rollout_sees_no_future_job():
    """The planner's choices depend on the visible queue and the robots only: two projects that agree on
    the first jobs and differ afterwards get the same first decisions."""
    import rollout
    import train

    env = rollout._env()
    a = train.test_project(7, True)
    b = a.model_copy(deep=True)
    b.jobs = a.jobs[:6] + list(reversed(a.jobs[6:]))
    policy = rollout.RolloutPolicy(samples=4, seed=0)
    firsts = []
    for project in (a, b):
        env.reset(seed=0, options={"project": project})
        first = policy(env)
        firsts.append((first, [s for _, s in policy.last_scores]))
    assert firsts[0] == firsts[1]


def test_scorer_on_is_ect_alone_is_ect():
    import distill
    import projects

    import spdl
    from spdl.gym import AssemblyEnv, ECTPolicy
    from spdl.gym.simulate import run_episode

    model = spdl.load(EXAMPLES / "paper_rl.spd")
    env = AssemblyEnv(model, query="event")
    w = np.zeros(len(distill.FEATURES))
    w[distill.FEATURES.index("is_ect")] = 1.0
    options = {"project": projects.make_project(model, 2)}
    a = run_episode(env, distill.ScorerPolicy(w), seed=0, options=options, keep_schedule=True)
    b = run_episode(env, ECTPolicy(), seed=0, options=options, keep_schedule=True)
    assert a.makespan == b.makespan and a.schedule.jobs == b.schedule.jobs


def test_extended_features_keep_the_base_columns():
    """``--features extended`` appends the two-job lookahead to the 18 features, which stay as they are."""
    import distill
    import rollout
    import train

    env = rollout._env()
    env.reset(seed=0, options={"project": train.test_project(3, True)})
    root = rollout.FastSim.from_env(env)
    acts = root.actions()
    ect = rollout.ect_action(root)
    base = distill.features(root, acts, ect)
    ext = distill.features(root, acts, ect, distill.EXTENDED)
    assert ext.shape == (len(acts), len(distill.EXTENDED))
    assert np.array_equal(ext[:, : len(distill.FEATURES)], base) and np.isfinite(ext).all()


def test_finetune_episodes_on_fastsim_are_the_envs():
    """finetune.py plays whole episodes on FastSim with the project's true jobs: the env's makespans, and the
    features of every state the env's scorer visits (the visible window only) bit for bit."""
    import distill
    import finetune
    import rollout

    from spdl.gym.simulate import run_episode

    w = np.asarray(json.loads((RUNS / "distilled-dist-event-rollout-n128-h1-s0.json").read_text())["weights"])
    env = rollout._env()
    for seed in (1000, 1001):
        ms = run_episode(env, distill.ScorerPolicy(w), seed=0, options={"project_seed": seed}).makespan
        assert finetune.play(finetune.true_sim(env, seed), w) == ms
        assert finetune.play(finetune.true_sim(env, seed), w, {}) == ms  # with the feature cache
    env.reset(seed=0, options={"project_seed": 1002})
    sim = finetune.true_sim(env, 1002)
    env.reset(seed=0, options={"project_seed": 1002})
    sim.settle()
    K = env.options_per_slot
    while True:
        valid, phi = distill.decision(env)
        acts = sim.actions()
        assert [None if a == env.wait_action else divmod(a, K) for a in valid] == acts
        assert np.array_equal(phi, distill.features(sim, acts, rollout.ect_action(sim)))
        a = valid[int(np.argmax(phi @ w))]
        sim.apply(acts[valid.index(a)])
        _, _, terminated, _, info = env.step(a)
        if terminated:
            assert sim.end == info["makespan"] and not sim.queue
            break


def test_es_step_is_deterministic_for_a_seed():
    import finetune

    w = np.asarray(json.loads((RUNS / "distilled-dist-event-rollout-n128-h1-s0.json").read_text())["weights"])
    steps = []
    for _ in range(2):
        g, info = finetune.es_step(w, np.random.default_rng([30_000, 5]), pairs=2, batch=2, sigma=0.2)
        steps.append((g.tolist(), info))
    assert steps[0] == steps[1] and np.isfinite(steps[0][0]).all()
    assert all(s >= 1000 for s in steps[0][1]["seeds"])  # training projects, never the test projects 0..99


COMMITTED = sorted(p for p in RUNS.glob("*.json") if p.name.startswith(("rollout-", "distilled-", "finetuned-")))


@pytest.mark.parametrize("path", [p for p in COMMITTED if p.name.startswith("rollout-")][:1] +
                         # one run of each distilled and fine-tuned configuration (its seed 0)
                         [p for p in COMMITTED if p.name.startswith(("distilled-", "finetuned-"))
                          and p.stem.endswith("-s0")],
                         ids=lambda p: p.stem)
def test_evaluate_reproduces_a_committed_row(path, capsys):
    import train

    meta = json.loads(path.read_text())
    few = meta["test_projects"][:2]
    assert train.evaluate(path, few) == meta["test_makespans"][:2]
    assert "matches the stored results" in capsys.readouterr().out


def test_there_are_committed_rows():
    assert any(p.name.startswith("rollout-") for p in COMMITTED)
