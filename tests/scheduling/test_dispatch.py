from pathlib import Path

import pytest

import spdl
from spdl.scheduling.dispatch import DispatchError, dispatch
from spdl.scheduling.verify import verify
from spdl.semantics.scenario import sample_project

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("method", ["greedy", "ect", "random"])
def test_dispatchers_produce_valid_schedules(method):
    for name in ("block_and_post.spd", "truss.spd"):
        model = spdl.load(ROOT / "examples" / name)
        schedule = dispatch(model, method, seed=3)
        assert verify(model, schedule) == [], name


def test_greedy_takes_the_fastest_robot_and_ect_counts_travel():
    model = spdl.loads("""
    operation work;
    robot near { at = (0, 0); speed = 1 m/s; can work = 5 s; }
    robot quick { at = (50, 0); speed = 1 m/s; can work = 1 s; }
    job j { at = (0, 0); plan { work } }
    """)
    assert dispatch(model, "greedy").jobs[0].robots == {"work": "quick"}  # 50 s away, but fastest
    assert dispatch(model, "ect").jobs[0].robots == {"work": "near"}


def test_random_is_seeded():
    model = sample_project(spdl.load(ROOT / "examples" / "paper_rl.spd"), seed=1)
    a, b, c = (dispatch(model, "random", seed=s) for s in (5, 5, 6))
    assert a == b and a.jobs != c.jobs


def test_paper_ordering_of_baselines():
    model = spdl.load(ROOT / "examples" / "paper_rl.spd")
    spans = {m: sum(dispatch(sample_project(model, seed=s), m).makespan for s in range(5)) for m in ("random", "greedy", "ect")}
    assert spans["ect"] < spans["greedy"] < spans["random"]


def test_stuck_dispatch_raises():
    model = spdl.loads("operation w;\nrobot r { can w = 1 s; }\njob j { plan { w } }\nstate { r.down = true; }\n")
    with pytest.raises(DispatchError):
        dispatch(model, "ect")
