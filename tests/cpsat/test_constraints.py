"""Generated models with every new rule: CP-SAT's schedules pass the checker, and no schedule the checker
accepts (the dispatcher's) beats one CP-SAT proves optimal, nor exists where CP-SAT proves none does."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spdl.cpsat import Options, solve
from spdl.diagnostics import SpdlError
from spdl.lang.pipeline import loads
from spdl.scheduling.dispatch import DispatchError, dispatch
from spdl.scheduling.verify import verify


@st.composite
def texts(draw) -> str:
    lines = ["model m { unit time = s; unit energy = J; }", "operation work;",
             f"resource dock {{ capacity = {draw(st.integers(1, 2))}; }}",
             f"resource bus {{ capacity = {draw(st.sampled_from([2, 2.5, 3]))} W; }}"]
    delivery = draw(st.integers(0, 12))
    lines.append(f"resource bolts {{ stock = {draw(st.integers(0, 3))}; deliveries = {{{delivery} s: 3}}; }}")
    for r in range(draw(st.integers(1, 2))):
        speed = draw(st.sampled_from(["", "speed = 1 m/s;"]))
        uses = draw(st.sampled_from(["", ", uses(bus, 1.5 W)"]))
        off = ""
        if draw(st.booleans()):
            lo = draw(st.integers(0, 8))
            off = f"unavailable = [({lo} s, {lo + draw(st.integers(1, 5))} s)];"
        lines.append(f"robot r{r} {{ at = ({draw(st.integers(0, 4))}, 0); {speed} can work = {draw(st.integers(1, 4))} s{uses}; {off} }}")
    n = draw(st.integers(2, 5))
    for j in range(n):
        parts = [f"at = ({draw(st.integers(0, 4))}, 0);"]
        if draw(st.booleans()):
            parts.append("plan { work }")
            if draw(st.booleans()):
                parts.append(f"duration = {draw(st.integers(1, 5))} s;")
        else:
            parts = [f"duration = {draw(st.integers(1, 4))} s;"]
        bus = draw(st.sampled_from([0.5, 1, 2]))
        parts.append(draw(st.sampled_from(["", "uses = dock;", f"uses = {{bus: {bus} W}};", f"uses = {{dock: 1, bus: {bus} W}};"])))
        if draw(st.integers(0, 2)) == 0:
            parts.append(f"consumes = {{bolts: {draw(st.integers(1, 2))}}};")
        if draw(st.integers(0, 3)) == 0:
            first = draw(st.integers(0, 10))
            parts.append(f"window = [({first} s, {first + draw(st.integers(8, 30))} s)];")
        if draw(st.booleans()):
            parts.append(f"due = {draw(st.integers(1, 15))} s;")
        lines.append(f"job j{j} {{ {' '.join(parts)} }}")
    arcs = [f"j{a} -> j{b}" for a in range(n) for b in range(a + 1, n) if draw(st.integers(0, 3)) == 0]
    if arcs:
        lines.append(f"precedence {', '.join(arcs)};")
    if draw(st.booleans()):
        lines[0] = "model m { unit time = s; unit energy = J; objective = [tardiness, makespan]; }"
    return "\n".join(lines)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(texts())
def test_generated_models_agree_with_the_checker(text):
    try:
        model = loads(text)
    except SpdlError:
        return  # a model the checks refuse (a demand above a capacity, a window too short, ...)
    try:
        other = dispatch(model, "ect", commit="early")
    except DispatchError:
        other = None
    valid = other is not None and verify(model, other) == []
    try:
        schedule = solve(model, Options(time_limit=5, workers=2))
    except SpdlError as error:
        assert not valid, f"CP-SAT found no schedule, but the checker accepts one: {error}"
        return
    assert verify(model, schedule) == []
    if valid and schedule.status == "optimal" and model.objective == ["makespan"]:
        assert schedule.makespan <= other.makespan  # type: ignore[union-attr]


# ------------------------------------------------------------------ operations alike
#: three welders of 2, 3 and 9 s; a weld needs two of them at once
ALIKE = """model m { unit time = s; unit energy = J; }
operation weld;
robot a { can weld = 9 s, energy(1 J); energy = 10 J; }
robot b { can weld = 3 s, energy(1 J); energy = 10 J; }
robot c { can weld = 2 s, energy(6 J); energy = %s J; }
job seam { plan { weld, weld } }
"""


def test_operations_alike_take_two_distinct_robots_and_last_as_the_slower():
    """One Boolean per robot for the group: two robots, distinct, the job as long as the slower of them."""
    model = loads(ALIKE % 10)
    schedule = solve(model, Options(time_limit=5, workers=1))
    assert schedule.status == "optimal" and schedule.makespan == 3
    (entry,) = schedule.jobs
    assert sorted(entry.robots) == ["weld", "weld#2"] and sorted(entry.robots.values()) == ["b", "c"]
    assert verify(model, schedule) == []


def test_operations_alike_count_each_robot_s_energy():
    """The group's literal per robot carries that robot's energy: without enough for its weld, the fast
    welder is left out and the slow one takes its place."""
    model = loads(ALIKE % 5)
    schedule = solve(model, Options(time_limit=5, workers=1))
    assert schedule.status == "optimal" and schedule.makespan == 9
    assert sorted(schedule.jobs[0].robots.values()) == ["a", "b"]
    assert verify(model, schedule) == []


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.integers(1, 9), min_size=2, max_size=4), st.integers(1, 3))
def test_operations_alike_reach_the_best_choice_of_robots(durations, need):
    """A job of ``need`` alike operations over robots of the given durations lasts the ``need``-th shortest."""
    from hypothesis import assume

    assume(need <= len(durations))
    robots = "\n".join(f"robot r{i} {{ can weld = {d} s; }}" for i, d in enumerate(durations))
    text = f"model m {{ unit time = s; }}\noperation weld;\n{robots}\njob seam {{ plan {{ {', '.join(['weld'] * need)} }} }}"
    model = loads(text)
    schedule = solve(model, Options(time_limit=5, workers=1))
    assert schedule.status == "optimal" and schedule.makespan == sorted(durations)[need - 1]
    assert len(set(schedule.jobs[0].robots.values())) == need and verify(model, schedule) == []


def test_operations_alike_on_circuits_keep_the_warm_start_s_hint():
    """Robots that travel: the model has circuits and keeps the dispatcher's hint, which names the group's
    literals by its first position; the schedule still takes two distinct robots and verifies."""
    text = ("model m { unit time = s; }\noperation weld;\n"
            + "\n".join(f"robot r{i} {{ at = ({i}, 0); speed = 1 m/s; can weld = {d} s; }}" for i, d in enumerate((4, 2, 3)))
            + "\njob one { at = (0, 0); plan { weld, weld } }\njob two { at = (2, 0); plan { weld, weld } }\n"
            + "job three { at = (1, 0); plan { weld } }\nprecedence one -> two;")
    model = loads(text)
    schedule = solve(model, Options(time_limit=5, workers=1))
    assert verify(model, schedule) == [] and schedule.status == "optimal"
    for entry in schedule.jobs:
        assert len(set(entry.robots.values())) == len(entry.robots)
