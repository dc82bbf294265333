"""Same semantics: on deterministic models the MDP's optimal value is the CP-SAT optimum.

With constant durations the MDP has one outcome per choice, so its minimum
expected makespan is the best makespan over its (non-anticipative, trivially)
policies; CP-SAT minimises over schedules. They agree when the MDP can do
whatever a schedule does: robots committed (and travelling) ahead of a job's
predecessors and of each other (``commit="early"``, the default), and waiting.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spdl
from spdl.cpsat import Options, solve
from spdl.scheduling.verify import verify

from .conftest import ROOT, mdp_of

FAST = Options(time_limit=10, workers=2, improve_seconds=0.1)


def cpsat_makespan(model) -> float:
    schedule = solve(model, FAST)
    assert schedule.status == "optimal"
    assert verify(model, schedule) == []
    return schedule.makespan


def agree(text: str, **options) -> float:
    model = spdl.loads(text) if isinstance(text, str) else text
    _, solution, _ = mdp_of(model, **options)
    expected = cpsat_makespan(model)
    assert solution.value() == pytest.approx(expected, abs=1e-9)
    return expected


def deterministic_block_and_post() -> str:
    text = (ROOT / "examples" / "block_and_post.spd").read_text()
    for old, new in (("normal(4, 0.5)", "4"), ("normal(12, 2)", "12"), ("normal(6, 1)", "6"),
                     ("normal(5, 0.5) s, minor(0.1, uniform(1, 3) s), major(0.02)", "5 s")):
        assert old in text
        text = text.replace(old, new)
    return text


BASE = """
operation grasp, weld, hold;
robot fast { can grasp = 1 s; }
robot slow { can grasp = 4 s; can hold = 2 s; }
robot welder { can weld = 5 s; }
"""

HANDMADE = {
    "block_and_post": (deterministic_block_and_post(), 43),
    "alternative plans": (BASE + "job j { plan slowly { grasp by slow } plan quickly { grasp by fast } }", 1),
    "two-robot plan": (BASE + "job together { plan { hold, weld } } job after { plan { grasp by slow } }"
                       " precedence together -> after;", 9),
    "continuity": (BASE + "job a { plan { grasp } } job b { plan { grasp } robots = [slow]; } precedence a -> b;"
                   " continuity a -> b on grasp;", 8),
    "no continuity": (BASE + "job a { plan { grasp } } job b { plan { grasp } robots = [slow]; } precedence a -> b;", 5),
    "travel order": ("""
        operation work;
        robot r { at = (0, 0); speed = 1 m/s; can work = 1 s; }
        job far { at = (10, 0); plan { work } }
        job near { at = (1, 0); plan { work } }""", 12),
    # the welder leaves at once and arrives when the holder is free: robots commit one by one
    "staggered robots": ("""
        operation a, b, k;
        robot walker { at = (0, 0); speed = 1 m/s; can a = 1 s; }
        robot keeper { at = (10, 0); speed = 1 m/s; can b = 1 s; can k = 10 s; }
        job keep { at = (10, 0); plan { k } }
        job pair { at = (10, 0); plan { a, b } }""", 11),
    # the second robot travels while the first job runs: commitment ahead of predecessors
    "pre-positioning": ("""
        operation a, b;
        robot first { at = (0, 0); speed = 1 m/s; can a = 10 s; }
        robot second { at = (0, 0); speed = 1 m/s; can b = 2 s; }
        job p { at = (0, 0); plan { a } }
        job s { at = (10, 0); plan { b } }
        precedence p -> s;""", 12),
    "release": ("""
        operation a;
        robot r { at = (0, 0); speed = 1 m/s; can a = 2 s; }
        job late { at = (3, 0); release = 7 s; plan { a } }
        job early { at = (0, 0); plan { a } }""", 9),
    "robot down": (BASE + "job j { plan { grasp } } state { fast.down = true; }", 4),
    "tick of two": ("""
        model m { tick = 2 s; }
        operation a;
        robot r { at = (0, 0); speed = 1 m/s; can a = 3 s; }
        job x { at = (3, 0); plan { a } }
        job y { at = (0, 0); plan { a } }""", None),
}


@pytest.mark.parametrize("name", list(HANDMADE))
def test_handmade_models_agree_with_cpsat(name):
    text, expected = HANDMADE[name]
    value = agree(text)
    if expected is not None:
        assert value == expected


def test_ready_commitment_loses_what_early_commitment_wins():
    # the documented difference of commit="ready" (a dispatcher's view, like the Gym env):
    # robots only go to jobs whose predecessors are done, all of a job's robots at once
    for name, ready in (("staggered robots", 21), ("pre-positioning", 22)):
        _, solution, _ = mdp_of(HANDMADE[name][0], commit="ready")
        assert solution.value() == ready


def test_snapshot_replanning_agrees(block_and_post):
    from spdl.semantics.snapshot import InProgress, Snapshot, apply_snapshot

    model = spdl.loads(deterministic_block_and_post())
    snap = Snapshot(time=14, done=["move_block"], robots={"gripper": {"at": "build"}},
                    in_progress=[])
    agree(apply_snapshot(model, snap))
    snap = Snapshot(time=14, done=["move_block"], in_progress=[InProgress(job="move_post", robots=["welder"], until=40)])
    agree(apply_snapshot(model, snap))


def test_job_without_location_is_refused_by_cpsat():
    # after a job with no location a robot leaves from where it was before; per-pair travel arcs
    # cannot express that, so CP-SAT refuses the construct (E606) instead of letting the robot jump
    with pytest.raises(spdl.SpdlError) as info:
        agree("""
        operation work;
        robot r { at = (0, 0); speed = 1 m/s; can work = 1 s; }
        job far { at = (10, 0); plan { work } }
        job nowhere { plan { work } }
        job far2 { at = (10, 0); plan { work } }
        job home { at = (0, 0); plan { work } }""")
    assert info.value.diagnostics[0].code == "E606" and "nowhere" in info.value.diagnostics[0].message


@st.composite
def models(draw):
    n_robots = draw(st.integers(1, 3))
    n_jobs = draw(st.integers(1, 4))
    ops = ["a", "b"]
    lines = ["operation a, b;"]
    for r in range(n_robots):
        x, y = draw(st.integers(0, 4)), draw(st.integers(0, 4))
        speed = draw(st.sampled_from(["1 m/s", "2 m/s", "0.5 m/s"]))
        abilities = [f"can {op} = {draw(st.integers(1, 4))} s;" for op in ops if draw(st.booleans()) or op == "a"]
        lines.append(f"robot r{r} {{ at = ({x}, {y}); speed = {speed}; {' '.join(abilities)} }}")
    capable = {op: [r for r in range(n_robots) if f"can {op}" in lines[1 + r]] for op in ops}
    for j in range(n_jobs):
        x, y = draw(st.integers(0, 4)), draw(st.integers(0, 4))
        plans = []
        for _ in range(draw(st.integers(1, 2))):
            if len(capable["b"]) and n_robots >= 2 and draw(st.booleans()) and \
                    len(set(capable["a"]) | set(capable["b"])) >= 2:
                plans.append("plan { a, b }")
            else:
                plans.append(f"plan {{ {draw(st.sampled_from([o for o in ops if capable[o]]))} }}")
        names = [f"p{i}" for i in range(len(plans))]
        body = " ".join(p.replace("plan ", f"plan {n} ", 1) for p, n in zip(plans, names, strict=True))
        lines.append(f"job j{j} {{ at = ({x}, {y}); {body} }}")
    for a in range(n_jobs):
        for b in range(a + 1, n_jobs):
            if draw(st.integers(0, 3)) == 0:
                lines.append(f"precedence j{a} -> j{b};")
    return "\n".join(lines)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(models())
def test_generated_models_agree_with_cpsat(text):
    compilation = spdl.compile_source(text)
    if not compilation.ok:  # e.g. a plan {a, b} no two distinct robots can staff
        return
    agree(compilation.model)
