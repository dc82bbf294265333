"""W008 and the earliest-finish bound behind it (spdl.lang.checks.earliest_finishes): the bound must never be
above the true earliest end, or `spdl check` would warn about a deadline a schedule meets."""

from __future__ import annotations

import random

import pytest

import spdl
from spdl.lang.checks import earliest_finishes
from spdl.semantics.timing import Timing

HEAD = """
model { unit time = s; unit distance = m; tick = 1 s; }
operation grasp, weld;
point a { at = (0, 0); }
point b { at = (10, 0); }
robot gripper { at = a; speed = 1 m/s; can grasp = 4 s; }
robot welder { at = b; can weld = 5 s; }
"""


def _w008(text: str) -> list:
    diagnostics = spdl.check(text)
    assert not [d for d in diagnostics if d.severity.value == "error"], diagnostics  # else W008 is not looked for
    return [d for d in diagnostics if d.code == "W008"]


def test_a_chain_longer_than_the_deadline_is_a_warning_at_the_deadline():
    text = HEAD + """
job fetch { at = b; plan { grasp } }
job fix { at = b; plan { weld } deadline = 14 s; }
precedence fetch -> fix;
"""
    (d,) = _w008(text)
    # the gripper walks 10 s to b, grasps 4 s, then the weld takes 5 s: 19 s at the earliest
    assert d.message == "job `fix` cannot meet its deadline: it cannot end before 19 s, the deadline is 14 s"
    assert d.severity.value == "warning" and d.span is not None and d.span.line == 10
    assert "`fetch` -> `fix`" in d.notes[0]
    assert spdl.loads(text)  # a warning: the model still loads
    assert not _w008(text.replace("deadline = 14 s", "deadline = 19 s"))


def test_releases_count_and_models_without_deadlines_are_not_bounded():
    text = HEAD + "job fix { at = b; plan { weld } release = 30 s; deadline = 32 s; }\n"
    (d,) = _w008(text)
    assert "cannot end before 35 s" in d.message
    assert not _w008(HEAD + "job fix { at = b; plan { weld } }\n")


def test_travel_is_left_out_where_it_would_not_be_a_bound():
    # within reach of the job a robot needs no travel; with a distance override the triangle inequality may fail
    far = HEAD + "job fetch { at = b; plan { grasp } deadline = 5 s; }\n"
    assert _w008(far)
    assert not _w008(far.replace("speed = 1 m/s;", "speed = 1 m/s; reach = 1 m;"))
    assert not _w008(far + "distance a -> b = 10 m;")


def _random_model(rng: random.Random) -> str:
    lines = ["model { unit time = s; unit distance = m; tick = 1 s; }", "operation grasp, weld, bolt;"]
    points = [(rng.randint(0, 9), rng.randint(0, 9)) for _ in range(4)]
    lines += [f"point p{i} {{ at = ({x}, {y}); }}" for i, (x, y) in enumerate(points)]
    for r in range(rng.randint(1, 3)):
        ops = rng.sample(["grasp", "weld", "bolt"], rng.randint(1, 3))
        abilities = " ".join(f"can {op} = {rng.randint(1, 6)} s;" for op in ops)
        speed = f"speed = {rng.choice([0.5, 1, 2])} m/s;" if rng.random() < 0.8 else ""
        reach = f"reach = {rng.choice([1, 3])} m;" if rng.random() < 0.3 else ""
        lines.append(f"robot r{r} {{ at = p{rng.randrange(4)}; {speed} {reach} {abilities} }}")
    jobs = rng.randint(2, 5)
    for j in range(jobs):
        plans = []
        for _ in range(rng.randint(1, 2)):
            ops = rng.sample(["grasp", "weld", "bolt"], rng.randint(1, 2))
            plans.append("plan { " + ", ".join(ops) + " }")
        release = f"release = {rng.randint(0, 8)} s;" if rng.random() < 0.3 else ""
        lines.append(f"job j{j} {{ at = p{rng.randrange(4)}; {' '.join(plans)} {release} }}")
    for a in range(jobs):
        for b in range(a + 1, jobs):
            if rng.random() < 0.35:
                lines.append(f"precedence j{a} -> j{b};")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("seed", range(30))
def test_the_bound_is_never_above_the_optimum(seed):
    """Against CP-SAT's proven earliest end of every job (random small models, shared robots, travel, reach)."""
    from ortools.sat.python import cp_model

    from spdl.cpsat import Options, compile_model

    rng = random.Random(seed)
    for _ in range(20):  # a model whose jobs can all be staffed
        diagnostics = spdl.check(text := _random_model(rng))
        if not any(d.severity.value == "error" for d in diagnostics):
            break
    else:
        pytest.skip("no staffable model drawn")
    model = spdl.loads(text)
    bounds = earliest_finishes(model, Timing(model))
    assert set(bounds) == {j.name for j in model.jobs}
    for job in model.jobs:
        c = compile_model(model, Options(warm_start=False))
        c.cp.minimize(c.end[job.name])
        solver = cp_model.CpSolver()
        solver.parameters.num_workers = 1
        solver.parameters.max_time_in_seconds = 5
        assert solver.solve(c.cp) == cp_model.OPTIMAL
        assert bounds[job.name][0] <= round(solver.objective_value), (job.name, text)
