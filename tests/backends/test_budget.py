"""The time limit bounds the whole solve; easy models are proven without a fixed warm-start phase."""

import time
from pathlib import Path

import spdl
from spdl.cpsat import Options, Progress, solve
from spdl.lang.importers import import_file
from spdl.scheduling.verify import verify
from spdl.semantics.scenario import get_scenario, sample_project

ROOT = Path(__file__).resolve().parents[2]


def test_the_time_limit_holds_on_a_model_that_cannot_be_proven():
    # 40 jobs of the paper's kind with travel: nobody proves these optimal in a second
    model = spdl.load(ROOT / "examples" / "paper_rl.spd")
    project = sample_project(model, get_scenario(model).model_copy(update={"jobs": 40}), seed=3)
    events: list[Progress] = []
    started = time.perf_counter()
    schedule = solve(project, Options(time_limit=1.5, workers=2, on_progress=events.append))
    wall = time.perf_counter() - started
    assert verify(project, schedule) == []
    assert schedule.status == "feasible" and (schedule.lower_bound is None or schedule.gap > 0)
    assert wall <= 1.5 + 0.35, wall
    assert schedule.solve_seconds <= 1.5 + 0.1 and schedule.compile_seconds < schedule.solve_seconds
    assert 0 <= schedule.best_seconds <= schedule.solve_seconds
    assert schedule.stages == {"makespan": schedule.makespan} and schedule.objective == schedule.makespan
    phases = [e.phase for e in events]
    assert phases[0] == "compile" and phases[-1] == "done" and "routes + cpsat" in phases
    best = [e.objective for e in events if e.objective is not None]
    assert best == sorted(best, reverse=True) and best[-1] == schedule.makespan


def test_a_job_shop_is_proven_at_once():
    model = spdl.loads(import_file(ROOT / "bench" / "data" / "ft06.txt"))
    schedule = solve(model, Options(time_limit=10, workers=2))
    assert schedule.status == "optimal" and schedule.makespan == 55 and schedule.gap == 0
    assert schedule.solve_seconds < 2.0  # no warm-start phase before CP-SAT


def test_a_lexicographic_objective_reports_every_stage():
    model = spdl.load(ROOT / "examples" / "block_and_post.spd")
    schedule = solve(model, Options(time_limit=5, objective=["makespan", "travel"]))
    assert verify(model, schedule) == []
    assert list(schedule.stages) == ["makespan", "travel"] and schedule.stages["makespan"] == 43
