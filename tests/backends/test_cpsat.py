"""Each rule of the shared semantics on a model whose optimum is known by hand."""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spdl
from spdl import ir
from spdl.cpsat import Options, compile_model, solve
from spdl.scheduling.verify import verify

ROOT = Path(__file__).resolve().parents[2]
FAST = Options(time_limit=5, workers=2, improve_seconds=0.2)


def solved(text: str, **options) -> tuple[ir.Model, spdl.scheduling.schedule.Schedule]:
    model = spdl.loads(text)
    schedule = solve(model, Options(**{**FAST.__dict__, **options}))
    assert verify(model, schedule) == []
    return model, schedule


def test_block_and_post_reaches_the_hand_optimum():
    # gripper: move_block 0-14 (grasp 4 s + carry 10 m at 1 m/s), back to storage 10 s,
    # move_post 24-38, then weld_post 38-43 with the welder (weld 5 s + 0.1 * 2 s minor delay,
    # / (1 - 0.02) restarts = 5.3 -> 5 ticks) while the gripper keeps holding (continuity).
    # Any other assignment is slower: the welder needs 20 s just to reach storage.
    model = spdl.load(ROOT / "examples" / "block_and_post.spd")
    schedule = solve(model, FAST)
    assert verify(model, schedule) == []
    assert schedule.status == "optimal" and schedule.makespan == 43
    weld = schedule.by_job()["weld_post"]
    assert weld.robots == {"grasp": "gripper", "weld": "welder"} and (weld.start, weld.end) == (38, 43)


BASE = """
operation grasp, weld, hold;
robot fast { can grasp = 1 s; }
robot slow { can grasp = 4 s; can hold = 2 s; }
robot welder { can weld = 5 s; }
"""


def test_alternative_plans_pick_the_faster_one():
    _, s = solved(BASE + "job j { plan slowly { grasp by slow } plan quickly { grasp by fast } }")
    assert s.makespan == 1 and s.jobs[0].plan == "quickly"


def test_two_robot_plan_starts_and_ends_together():
    # hold (2 s) and weld (5 s) together: both robots busy 0-5, so slow's next job starts at 5
    _, s = solved(BASE + """
    job together { plan { hold, weld } }
    job after { plan { grasp by slow } }
    precedence together -> after;
    """)
    jobs = s.by_job()
    assert (jobs["together"].start, jobs["together"].end) == (0, 5) and s.makespan == 9


def test_continuity_forces_the_same_robot():
    text = BASE + """
    job a { plan { grasp } }
    job b { plan { grasp } robots = [slow]; }
    precedence a -> b;
    """
    _, free = solved(text)
    assert free.makespan == 5  # fast does a (1 s), slow does b (4 s)
    _, held = solved(text + "continuity a -> b on grasp;")
    assert held.makespan == 8 and held.by_job()["a"].robots == {"grasp": "slow"}


def test_travel_changes_the_optimal_order():
    # from x=0: near (x=1) then far (x=10): 1+1+9+1 = 12; far first would be 10+1+9+1 = 21
    _, s = solved("""
    operation work;
    robot r { at = (0, 0); speed = 1 m/s; can work = 1 s; }
    job far { at = (10, 0); plan { work } }
    job near { at = (1, 0); plan { work } }
    """)
    assert s.makespan == 12 and [j.job for j in s.jobs] == ["near", "far"]


def test_a_down_robot_is_avoided():
    model, s = solved(BASE + "job j { plan { grasp } }\nstate { fast.down = true; }")
    assert s.makespan == 4 and s.jobs[0].robots == {"grasp": "slow"}


def test_infeasible_deadline_is_explained_at_the_source():
    model = spdl.loads(BASE + "job j { plan { weld } deadline = 2 s; }", filename="late.spd")
    with pytest.raises(spdl.SpdlError) as info:
        solve(model, FAST)
    (d,) = info.value.diagnostics
    assert d.code == "E601" and d.span.line == 6 and "deadline" in d.message


def test_infeasible_energy_budget_is_explained():
    model = spdl.loads("""
    operation work;
    robot r { energy = 10 J; can work = 1 s, energy(6 J); }
    job a { plan { work } }
    job b { plan { work } }
    """, filename="energy.spd")
    with pytest.raises(spdl.SpdlError) as info:
        solve(model, FAST)
    assert [d.code for d in info.value.diagnostics] == ["E602"]
    assert info.value.diagnostics[0].span.line == 3


def test_weighted_completion_and_lexicographic_objectives():
    text = """
    operation work;
    robot r { can work = 1 s; }
    job light { plan { work } weight = 1; }
    job heavy { plan { work } weight = 10; }
    """
    _, s = solved(text, objective=["weighted_completion"])
    assert [j.job for j in s.jobs] == ["heavy", "light"] and s.objective == pytest.approx(12)
    _, s = solved(text, objective=["makespan", "weighted_completion"])
    assert s.makespan == 2 and [j.job for j in s.jobs] == ["heavy", "light"]


def test_quantile_durations():
    model = spdl.loads("operation w;\nrobot r { can w = uniform(0, 10) s; }\njob j { plan { w } }\n")
    assert solve(model, Options(**{**FAST.__dict__, "duration": "p90"})).makespan == 9


def test_compile_summary_and_export(tmp_path):
    c = compile_model(spdl.load(ROOT / "examples" / "block_and_post.spd"))
    summary = c.summary()
    assert summary["variables"] > 0 and summary["horizon"] == 43 and summary["tick"] == 1.0
    c.cp.export_to_file(str(tmp_path / "m.pbtxt"))
    assert "variables" in (tmp_path / "m.pbtxt").read_text()


def test_without_travel_the_horizon_is_the_safe_sum_not_the_warm_start():
    # CP-SAT proves job shops faster in the wider domains (docs/benchmarks.md: la19); with travel the warm
    # start's makespan stays the horizon (block_and_post: 43 above)
    from spdl.lang.importers import import_file
    from spdl.semantics.instance import Instance

    model = spdl.loads(import_file(ROOT / "bench" / "data" / "ft06.txt"))
    instance = Instance(model)
    total = sum(max(o.duration for o in spec.options) for spec in instance.jobs)
    c = compile_model(model, FAST)
    assert c.warm is not None and c.timing.ticks(c.warm.makespan) < total
    assert c.horizon == total == 197


def test_ft06_is_proven_optimal():
    from spdl.lang.importers import import_file

    model = spdl.loads(import_file(ROOT / "bench" / "data" / "ft06.txt"))
    schedule = solve(model, Options(time_limit=30, workers=2))
    assert schedule.status == "optimal" and schedule.makespan == 55
    assert verify(model, schedule) == []


# ---------------------------------------------------------------- generated models


@st.composite
def models(draw):
    n_ops = draw(st.integers(1, 3))
    ops = [f"op{i}" for i in range(n_ops)]
    robots = []
    for r in range(draw(st.integers(1, 3))):
        abilities = [ir.Ability(operation=o, duration={"kind": "constant", "value": draw(st.integers(1, 6))})
                     for o in ops if draw(st.booleans()) or o == ops[r % n_ops]]
        robots.append(ir.Robot(name=f"r{r}", location=ir.Location(coords=(draw(st.integers(0, 5)), 0)),
                               speed=draw(st.sampled_from([None, 1.0, 2.0])), abilities=abilities))
    jobs = []
    for j in range(draw(st.integers(1, 6))):
        plans = []
        for p in range(draw(st.integers(1, 2))):
            chosen = draw(st.lists(st.sampled_from(ops), min_size=1, max_size=min(2, len(robots)), unique=True))
            plans.append(ir.Plan(name=f"p{p}", operations=[ir.PlanOperation(operation=o) for o in chosen]))
        where = ir.Location(coords=(draw(st.integers(0, 8)), draw(st.integers(0, 8))))
        jobs.append(ir.Job(name=f"j{j}", start=where, end=where, plans=plans,
                           release=draw(st.sampled_from([0.0, 0.0, 3.0]))))
    arcs = [ir.Arc(source=f"j{a}", target=f"j{b}") for a in range(len(jobs)) for b in range(a + 1, len(jobs))
            if draw(st.integers(0, 3)) == 0]
    model = ir.Model(operations=[ir.Operation(name=o) for o in ops], robots=robots, jobs=jobs, precedence=arcs)
    return model


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models())
def test_generated_models_schedules_pass_the_checker(model):
    if any(d.is_error for d in spdl.validate(model)):
        return  # an unstaffable job: nothing to schedule
    schedule = solve(model, Options(time_limit=2, workers=1, improve_seconds=0.1))
    assert verify(model, schedule) == []
    assert schedule.makespan >= schedule.lower_bound - 1e-9


@pytest.mark.slow
def test_truss_solves_and_verifies():
    model = spdl.load(ROOT / "examples" / "truss.spd")
    schedule = solve(model, Options(time_limit=15, workers=2))
    assert schedule.status in ("optimal", "feasible")
    assert verify(model, schedule) == []
    assert schedule.lower_bound <= schedule.makespan


def test_every_variable_is_hinted():
    c = compile_model(spdl.load(ROOT / "examples" / "block_and_post.spd"))
    hinted = set(c.cp.proto.solution_hint.vars)
    guards = {literal.index for literal, _ in c.groups}
    unhinted = [v.name for i, v in enumerate(c.cp.proto.variables) if i not in hinted and i not in guards]
    assert unhinted == []


def test_out_of_time_returns_the_valid_warm_start():
    from spdl.semantics.scenario import sample_project

    project = sample_project(spdl.load(ROOT / "examples" / "paper_rl.spd"), seed=0)
    schedule = solve(project, Options(time_limit=0.01, workers=1, improve_seconds=0))
    assert schedule.status in ("feasible", "optimal") and verify(project, schedule) == []
