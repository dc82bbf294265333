"""spdl.execution: replanning gives valid plans, replay = replan when nothing deviates, the executors agree."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from extras import require_extra

import spdl
from spdl.execution import executor
from spdl.execution.execute import Context, ExecuteOptions, PlanRunner, RuleRunner, execute, initial_plan
from spdl.scheduling.verify import verify
from spdl.semantics.simulator import Simulator
from spdl.semantics.snapshot import apply_snapshot

#: a weld that fails half the time (a major failure restarts it): every episode deviates
FAILING = """
model failing { unit time = s; unit distance = m; metric = euclidean; }
operation grasp, weld;
point storage { at = (0, 0); } point build { at = (4, 0); }
component part { start = storage; goal = build; }
robot arm { at = storage; speed = 1 m/s; can grasp = normal(4, 1) s; can weld = 12 s; }
robot welder { at = build; speed = 0.5 m/s; can weld = 5 s, major(0.5); can grasp = 6 s; }
job move_part { move = part; plan { grasp } }
job fix_a { at = build; plan { weld } }
job fix_b { at = build; plan { weld } }
job fix_c { at = build; plan { grasp, weld } }
precedence move_part -> fix_a; precedence move_part -> fix_c;
continuity move_part -> fix_c on grasp;
"""

#: block_and_post with constant durations
DETERMINISTIC = """
model fixed { unit time = s; unit distance = m; metric = euclidean; }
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
job extra { at = build; plan { weld } plan { grasp } }
precedence move_block -> move_post -> weld_post;
continuity move_post -> weld_post on grasp;
"""

FAST = ExecuteOptions(plan_time=1.0, replan_time=0.2)


def _makespans(results):
    return [[(e.index, e.seed, e.makespan, e.replans) for e in r.episodes] for r in results]


def test_replan_after_forced_failures_gives_valid_plans():
    model = spdl.loads(FAILING)
    options = ExecuteOptions(plan_time=1.0, replan_time=0.2, trace=True, threshold="1")
    schedule, _, _ = initial_plan(model, options)
    runner = PlanRunner(Context(model, "replan", 0, options, schedule))
    replans = 0
    for i in range(8):
        episode = runner((i, executor.item_seed(3, i)))
        assert episode.makespan is not None and episode.stuck is None
        for record in episode.trace:
            assert record.schedule is not None, record.status
            assert verify(record.model, record.schedule) == []
            assert {e.job for e in record.schedule.jobs} == {j.name for j in record.model.jobs
                                                             if j.name not in record.model.state.jobs_done}
        replans += episode.replans
    assert replans >= 4  # the failures were seen and replanned


def test_a_replan_is_taken_only_when_better_on_the_sampled_futures():
    """Each replan is judged on the same sampled futures as the plan being followed: it is taken only when
    their mean makespan is lower, and kept out (the plan followed on) otherwise; 0 futures takes every one."""
    model = spdl.loads(FAILING)
    guarded = ExecuteOptions(plan_time=1.0, replan_time=0.2, trace=True, threshold="1", replan_futures=8)
    schedule, _, _ = initial_plan(model, guarded)
    runner = PlanRunner(Context(model, "replan", 0, guarded, schedule))
    taken = kept = 0
    for i in range(8):
        episode = runner((i, executor.item_seed(3, i)))
        assert episode.makespan is not None
        for record in episode.trace:
            if record.futures is None:
                continue
            followed, replanned = record.futures
            if record.status.startswith("kept the plan"):
                kept += 1
                assert replanned >= followed - 1e-9
            else:
                taken += 1
                assert replanned < followed
    assert taken + kept >= 4
    always = ExecuteOptions(plan_time=1.0, replan_time=0.2, trace=True, threshold="1", replan_futures=0)
    runner = PlanRunner(Context(model, "replan", 0, always, schedule))
    episode = runner((0, executor.item_seed(3, 0)))
    assert episode.trace and all(r.futures is None and not r.status.startswith("kept") for r in episode.trace)


def test_the_sampled_futures_leave_the_episode_s_own_draws_alone():
    """A replan that is never taken leaves replan's episodes exactly replay's, draw for draw: the futures are
    sampled from streams of their own, never from the episode's (which would also let a policy see them)."""
    model = spdl.loads(FAILING)
    options = ExecuteOptions(plan_time=1.0, replan_time=0.2, threshold="1", replan_futures=4)
    schedule, _, _ = initial_plan(model, options)
    replay = PlanRunner(Context(model, "replay", 0, options, schedule))
    replan = PlanRunner(Context(model, "replan", 0, options, schedule))

    class Never:  # a guard that never takes the replan: only the futures' sampling differs from replay
        def __init__(self, ends, deadline=None):
            self.ends, self.mean = ends, 0.0

        def better_than(self, other):
            return False

    import spdl.execution.execute as module

    original = module.Futures
    module.Futures = Never  # type: ignore[misc,assignment]
    try:
        judged = 0
        for i in range(6):
            item = (i, executor.item_seed(5, i))
            a, b = replay(item), replan(item)
            assert a.makespan == b.makespan
            judged += b.replans
        assert judged >= 3  # replans were made and judged, and none changed the episode
    finally:
        module.Futures = original


def test_snapshot_of_a_running_simulation_applies():
    model = spdl.loads(FAILING)
    sim = Simulator(model, "sample", commit="early")
    sim.load(sim.job_specs(model, {}), 4, np.random.default_rng(1))
    welder = sim.robot_index["welder"]
    sim.assign(0, sim.jobs[0].options[0])  # the arm carries the part
    sim.assign(2, next(o for o in sim.jobs[2].options if o.robots == (welder,)))
    sim.advance_to(3)
    snapshot = sim.snapshot()
    assert snapshot.time == 3 and {p.job for p in snapshot.in_progress} == {"move_part", "fix_b"}
    replanned = apply_snapshot(model, snapshot)
    assert set(replanned.state.jobs_done) == {"move_part", "fix_b"}
    # the arm goes on to a later job: move_part is done for the planner (one job in progress per robot)
    sim.assign(1, next(o for o in sim.jobs[1].options if o.robots == (sim.robot_index["arm"],)))
    assert {p.job for p in sim.snapshot().in_progress} == {"fix_a", "fix_b"}


def test_replay_and_replan_identical_on_a_deterministic_model():
    model = spdl.loads(DETERMINISTIC)
    options = ExecuteOptions(plan_time=1.0, replan_time=0.2, keep_schedule=True, threshold="0%")
    replay, replan = execute(model, ["replay", "replan"], 3, 0, options=options)
    assert replan.summary()["replans_per_episode"] == 0
    for a, b in zip(replay.episodes, replan.episodes, strict=True):
        assert a.makespan == b.makespan == replay.plan_makespan
        assert a.schedule.jobs == b.schedule.jobs
    assert verify(model, replay.episodes[0].schedule) == []


def test_local_pool_equals_serial():
    model = spdl.loads(FAILING)
    serial = execute(model, ["replan", "ect"], 6, 5, options=FAST, workers=1)
    pooled = execute(model, ["replan", "ect"], 6, 5, options=FAST, workers=2,
                     plans={"mean": serial[0].plan_makespan and initial_plan(model, FAST)[0]})
    assert _makespans(serial) == _makespans(pooled)
    assert serial[0].summary(5)["mean_ci"] == pooled[0].summary(5)["mean_ci"]


@pytest.mark.extra
def test_ray_equals_local():
    ray = require_extra("ray")

    model = spdl.loads(FAILING)
    plans = {"mean": initial_plan(model, FAST)[0]}
    local = execute(model, ["replan", "greedy"], 6, 9, options=FAST, workers=1, plans=plans)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = execute(model, ["replan", "greedy"], 6, 9, options=FAST, workers=2, ray="local", plans=plans)
    finally:
        ray.shutdown()
    assert _makespans(local) == _makespans(remote)


def _explode(context):
    def run(item):
        if item == 2:
            raise ValueError("episode two breaks")
        return item * context
    return run


def test_a_failing_item_is_reported_with_the_others_kept():
    outcomes = executor.run(_explode, 10, [0, 1, 2, 3], workers=2)
    assert [o.value for o in outcomes] == [0, 10, None, 30]
    assert outcomes[2].error == "ValueError: episode two breaks" and "Traceback" in outcomes[2].traceback


UNGUARDED = """
from spdl.execution import executor

def double(context):
    return lambda item: 2 * item

print(executor.run(double, None, [1, 2, 3, 4], workers=2))
"""


def test_a_pool_that_cannot_start_says_why(tmp_path):
    """A script without a `__main__` guard: every spawned worker dies re-importing it; the run fails once,
    saying what to change, instead of reporting every item as a broken pool."""
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode != 0
    assert "PoolStartError" in done.stderr and 'if __name__ == "__main__":' in done.stderr


def test_seeds_depend_on_run_and_index_only():
    assert executor.item_seed(0, 3) == executor.item_seed(0, 3) != executor.item_seed(1, 3)
    assert len({executor.item_seed(0, i) for i in range(100)}) == 100


def test_rules_run_as_in_the_gym_env():
    from spdl.gym.env import AssemblyEnv
    from spdl.gym.policies import ECTPolicy
    from spdl.gym.simulate import run_episode

    model = spdl.load("examples/block_and_post.spd")
    runner = RuleRunner(Context(model, "ect", 0, ExecuteOptions()))
    env = AssemblyEnv(model, jobs="model", query="event", distances=False, observation="flat", reward="makespan")
    for seed in (1, 2, 3):
        assert runner((0, seed)).makespan == run_episode(env, ECTPolicy(), seed=seed).makespan


def test_mdp_policy_mean_covers_the_exact_value():
    from spdl.gym.env import AssemblyEnv
    from spdl.mdp.gym_bridge import bridge_for

    text = """
model tables { unit time = s; }
operation work, weld;
robot a { can work = {2: 0.5, 6: 0.5} s; can weld = 3 s; }
robot b { can work = {3: 0.7, 4: 0.3} s, minor(0.3, {1: 0.5, 2: 0.5} s); can weld = {2: 0.6, 5: 0.4} s; }
job j1 { plan { work } }
job j2 { plan { work } }
job j3 { plan { weld } }
precedence j1 -> j3;
"""
    model = spdl.loads(text)
    env = AssemblyEnv(model, jobs="model", query="event", distances=False, observation="flat", reward="makespan")
    value = bridge_for(env).value
    (mdp,) = execute(model, ["mdp"], 600, 0)
    low, high = mdp.summary()["mean_ci99"]
    assert low <= value <= high


@pytest.mark.parametrize("text", ["10%", "30", "2.5", ".5%"])
def test_thresholds(text):
    from spdl.execution.execute import parse_threshold

    assert parse_threshold(text)[0] > 0


def test_cli_execute_json_and_plot(tmp_path):
    import json
    import subprocess
    import sys

    plot = tmp_path / "ecdf.png"
    done = subprocess.run([sys.executable, "-m", "spdl", "execute", "examples/block_and_post.spd", "-p", "replay,ect",
                           "-n", "5", "--format", "json", "--plot", str(plot), "--plan-time", "0.5"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert [p["policy"] for p in data["policies"]] == ["replay", "ect"]
    assert len(data["policies"][0]["makespans"]) == 5 and plot.stat().st_size > 1000


def test_robust_plans_on_a_percentile():
    model = spdl.loads(FAILING)
    options = ExecuteOptions(plan_time=1.0, replan_time=0.2, trace=True, threshold="1", duration="p90")
    replay, replan = execute(model, ["replay", "replan"], 4, 2, options=options)
    assert replay.plan_makespan >= execute(model, ["replay"], 1, 2, options=FAST)[0].plan_makespan
    records = [r for e in replan.episodes for r in e.trace]
    assert records and all(r.schedule.duration == "p90" and verify(r.model, r.schedule) == [] for r in records)


ROUTED = """
model routed { metric = manhattan; objective = makespan; }
operation visit;
robot a { at = (0, 0); speed = 1 m/s; can visit = 1 s; }
robot b { at = (9, 9); speed = 1 m/s; can visit = 2 s; }
""" + "".join(f"job v{i} {{ at = ({(i * 7) % 10}, {(i * 3) % 10}); plan {{ visit }} }}\n" for i in range(24))


def test_the_initial_plan_is_reproducible_and_no_worse_for_its_routes_search():
    from spdl.execution.plan import plan

    model = spdl.loads(ROUTED)
    without = plan(model, budget=0.2, route_steps=0)
    first = plan(model, budget=0.2, route_steps=300)
    again = plan(model, budget=0.2, route_steps=300)
    assert verify(model, first.schedule) == []
    assert first.schedule.jobs == again.schedule.jobs  # counted in steps: the same plan on any machine
    assert first.schedule.makespan <= without.schedule.makespan


def test_a_replan_must_be_better_beyond_chance_in_the_same_futures():
    """The paired one-sided test: consistently shorter is taken, a lower mean from noise is not, fewer misses
    of the deadline come first, and a plan that fails to complete in some future never wins."""
    from spdl.execution.execute import Futures

    assert Futures([10.0, 10.0, 10.0]).better_than(Futures([11.0, 10.0, 12.0]))
    assert not Futures([10.0, 12.0, 9.0]).better_than(Futures([11.0, 10.0, 11.0]))  # lower mean, but noise
    assert not Futures([10.0, 10.0]).better_than(Futures([10.0, 10.0]))  # a tie keeps the plan
    assert Futures([12.0, 12.0], deadline=12.5).better_than(Futures([10.0, 13.0], deadline=12.5))  # fewer misses
    assert not Futures([5.0, None]).better_than(Futures([9.0, 9.0]))
    assert Futures([9.0, 9.0]).better_than(Futures([5.0, None]))
