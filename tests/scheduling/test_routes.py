"""The routes search (ruin and recreate) on small models whose optimum is known."""

from pathlib import Path

import spdl
from spdl.scheduling.dispatch import dispatch
from spdl.scheduling.routes import Routes, improve_routes
from spdl.scheduling.verify import verify
from spdl.semantics.instance import Instance

LINE = """
model line { metric = manhattan; objective = makespan; }
operation visit;
robot a { at = (0, 0); speed = 1 m/s; can visit = 1 s; }
robot b { at = (10, 0); speed = 1 m/s; can visit = 1 s; }
""" + "".join(f"job j{i} {{ at = ({x}, 0); plan {{ visit }} }}\n" for i, x in enumerate([9, 1, 8, 2, 7, 3, 6, 4]))


def test_two_robots_split_a_line_at_its_middle():
    # a does 1, 2, 3, 4 (4 s travel + 4 s work = 8); b does 9, 8, 7, 6 (the same): 8 is optimal
    model = spdl.loads(LINE)
    instance = Instance(model)
    warm = dispatch(model, "greedy", commit="early", instance=instance)
    best = improve_routes(model, warm, 1.0, seed=1, instance=instance)
    assert verify(model, best) == [] and best.makespan == 8


def test_decoding_keeps_precedence_and_continuity():
    text = """
    operation grasp, weld;
    point p { at = (0, 0); } point q { at = (5, 0); }
    robot g { at = p; speed = 1 m/s; can grasp = 2 s; }
    robot w { at = q; speed = 1 m/s; can weld = 3 s; }
    job a { at = p; plan { grasp } }
    job b { at = q; plan { grasp, weld } }
    job c { at = q; plan { weld } }
    precedence a -> b; precedence c -> b;
    continuity a -> b on grasp;
    """
    model = spdl.loads(text)
    instance = Instance(model)
    warm = dispatch(model, "ect", commit="early", instance=instance)
    best = improve_routes(model, warm, 0.5, seed=0, instance=instance)
    assert verify(model, best) == [] and best.makespan <= warm.makespan
    routes = Routes(instance)
    choice, seqs = routes.from_schedule(best)
    cost, *_ = routes.cost(choice, seqs)
    assert cost[0] == 0 and cost[1] * instance.tick == best.makespan


def test_the_map_draws_every_robots_route(tmp_path):
    import pytest

    pytest.importorskip("matplotlib")
    from spdl.scheduling.gantt import plot_map

    model = spdl.loads(LINE)
    schedule = dispatch(model, "ect", commit="early")
    out = plot_map(model, schedule, tmp_path / "routes.svg")
    text = out.read_text()
    assert out.suffix == ".svg" and "a (" in text and "b (" in text
    with pytest.raises(ValueError):
        plot_map(model, schedule, tmp_path / "routes.pdf")


def test_large_models_skip_the_cpsat_model(monkeypatch):
    from spdl.backends import cpsat
    from spdl.semantics.scenario import get_scenario, sample_project

    monkeypatch.setattr(cpsat, "LEAN_ABOVE", 10)
    model = spdl.load(Path(__file__).resolve().parents[2] / "examples" / "paper_rl.spd")
    project = sample_project(model, get_scenario(model).model_copy(update={"jobs": 30}), seed=1)
    schedule = cpsat.solve(project, cpsat.Options(time_limit=1.0, workers=1))
    assert verify(project, schedule) == [] and schedule.status == "feasible" and schedule.lower_bound is None
    assert schedule.makespan <= dispatch(project, "ect", commit="early").makespan
