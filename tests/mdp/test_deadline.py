"""The maximum probability of finishing by a deadline (``spdl mdp --deadline``): exact, the same in every
way of building the MDP, equal to CP-SAT's optimum on deterministic models, bounded, and in the command."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import spdl
from spdl.cpsat import Options, solve
from spdl.mdp.build import MdpError
from spdl.mdp.solve import deadline_probability

from .conftest import ROOT, STOCHASTIC, mdp_of

#: two robots, three jobs, constant durations: finishing by T is certain from the optimum on, impossible before
FIXED = """
model fixed { unit time = s; }
operation grasp, weld;
robot r1 { can grasp = 3 s; can weld = 5 s; }
robot r2 { can grasp = 4 s; can weld = 2 s; }
job a { plan { grasp } }
job b { plan { weld } }
job c { plan { grasp, weld } }
precedence a -> c;
"""


def test_a_deterministic_model_finishes_by_its_optimum_and_not_before():
    model = spdl.loads(FIXED)
    optimum = solve(model, Options(time_limit=5, workers=1))
    assert optimum.status == "optimal"
    mdp, _, _ = mdp_of(model)
    assert deadline_probability(mdp, optimum.makespan).value(mdp.init) == 1.0
    assert deadline_probability(mdp, optimum.makespan - 1).value(mdp.init) == 0.0


def test_the_probability_rises_with_the_deadline_to_one():
    mdp, solution, _ = mdp_of(STOCHASTIC)
    values = [deadline_probability(mdp, t).value(mdp.init) for t in range(0, 40)]
    assert values[0] == 0.0 and values[-1] == pytest.approx(1.0, abs=1e-6)
    assert all(a <= b + 1e-15 for a, b in zip(values, values[1:], strict=False))
    # E[M] = sum over t of P(M > t) under the mean-optimal policy, and per t no policy is done by t more
    # often than the deadline-optimal one: the minimum expected makespan is at least sum (1 - Pmax_t)
    assert solution.value() >= sum(1 - v for v in values) * mdp.tick - 1e-6


@pytest.mark.parametrize("options", [{"restarts": "loop"}, {"commit": "ready"}, {"advance": "tick", "commit": "ready"}])
def test_every_way_of_building_the_mdp_gives_the_same_probabilities(options):
    model = spdl.load(ROOT / "examples" / "block_and_post.spd")
    base, _, _ = mdp_of(model)
    other, _, _ = mdp_of(model, **options)
    for deadline in (40, 42, 45, 60):
        assert deadline_probability(other, deadline).value(other.init) == pytest.approx(
            deadline_probability(base, deadline).value(base.init), abs=1e-8)


def test_a_far_deadline_stops_once_nothing_changes_and_a_costly_one_is_refused():
    mdp, _, _ = mdp_of(spdl.load(ROOT / "examples" / "block_and_post.spd"))
    far = deadline_probability(mdp, 1e9)
    assert far.value(mdp.init) == pytest.approx(1.0, abs=1e-9) and far.seconds < 60
    with pytest.raises(MdpError, match="coarsen --tick"):
        deadline_probability(mdp, 45, max_work=10 * mdp.n_transitions)


def test_the_command_reports_the_deadline(tmp_path):
    path = ROOT / "examples" / "block_and_post.spd"
    run = [sys.executable, "-m", "spdl", "mdp", str(path)]
    text = subprocess.run(run + ["--deadline", "45"], capture_output=True, text=True, check=False)
    assert text.returncode == 0, text.stderr
    assert "P(done by 45 s)" in text.stdout and "0.942854" in text.stdout
    done = subprocess.run(run + ["--deadline", "0.75 min", "--format", "json"], capture_output=True, text=True,
                          check=False)
    data = json.loads(done.stdout)["deadline"]
    assert data["at"] == 45.0 and data["ticks"] == 45 and data["probability"] == pytest.approx(0.9428536147787685)
    assert data["first"]["action"] == "commit"
    bad = subprocess.run(run + ["--deadline", "soon"], capture_output=True, text=True, check=False)
    assert bad.returncode != 0 and "a time such as" in bad.stderr and "Traceback" not in bad.stderr
