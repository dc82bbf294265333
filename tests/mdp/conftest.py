from __future__ import annotations

from pathlib import Path

import pytest
from extras import require_extra

import spdl
from spdl.mdp import MdpOptions, solve_model

ROOT = Path(__file__).resolve().parents[2]

#: a small stochastic model: minor and major failures, travel, a two-robot job
STOCHASTIC = """
operation grasp, weld;
point a { at = (0, 0); } point b { at = (3, 0); }
robot r1 { at = a; speed = 1 m/s; can grasp = normal(3, 1) s; can weld = uniform(2, 4) s, major(0.1); }
robot r2 { at = b; speed = 1 m/s; can grasp = triangular(1, 2, 4) s, minor(0.2, {1: 0.5, 2: 0.5} s);
           can weld = {2: 0.5, 3: 0.5} s, major(0.2); }
job j1 { at = a; plan { grasp } }
job j2 { at = b; plan { weld } }
job j3 { at = a; plan { grasp, weld } }
precedence j1 -> j3; precedence j2 -> j3;
"""


def mdp_of(text_or_model, **options):
    """``(mdp, solution, policy)`` of a model text (or model) with the given MdpOptions."""
    model = spdl.loads(text_or_model) if isinstance(text_or_model, str) else text_or_model
    return solve_model(model, MdpOptions(progress=False, **options))


def storm_value(path: str, initial: bool = True) -> float:
    """Storm's Rmin=? [F "done"] of a DRN file (policy iteration, precision 1e-12)."""
    stormpy = require_extra("stormpy")
    from stormpy.environments import MinMaxMethod

    model = stormpy.build_model_from_drn(str(path))
    prop = stormpy.parse_properties('Rmin=? [F "done"]')[0]
    env = stormpy.Environment()
    minmax = env.solver().min_max()
    minmax.precision = stormpy.Rational("1e-12")
    minmax.method = MinMaxMethod.POLICY_ITERATION
    result = stormpy.model_checking(model, prop, environment=env)
    return result.get_value(model.initial_states[0])


@pytest.fixture
def block_and_post() -> spdl.Model:
    return spdl.load(ROOT / "examples" / "block_and_post.spd")
