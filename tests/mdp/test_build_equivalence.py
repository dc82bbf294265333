"""The enumeration's output is pinned: states (their interned ids, in discovery order), the matrix's
structure, row groups and labels, and the value, of models that between them take every path of
``spdl/mdp/build.py`` that a faster builder could get wrong (travel, two-robot plans, minor and major
failures folded and as cycles, carried components, attempts that may take no time, so that two outcomes of
one advance lead to the same successor and are merged).

The figures are those of the builder before it was made faster (commit 8d467ba); the optimised one must
give the same MDP, bit for bit: the structure is compared through a digest, the value to 1e-9. When the
construction changes on purpose, regenerate them with :func:`structure_digest` (and say why in the commit)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import spdl
from spdl.mdp.build import Mdp, MdpOptions, build
from spdl.mdp.solve import solve

from .conftest import ROOT, STOCHASTIC

#: a move job whose robot may grasp in no time and restarts on a major failure: while it carries its part,
#: its next event ends the carry with the attempt, which restarts to 0 or continues at 0 (two outcomes, one
#: successor), and a second job's weld may take no time too
ZERO_ATTEMPTS = """
model dup { unit time = s; unit distance = m; metric = manhattan; }
operation grasp, weld;
point a { at = (0, 0); } point b { at = (2, 0); }
component part { start = a; goal = b; }
robot r1 { at = a; speed = 1 m/s; can grasp = {0: 0.5, 3: 0.5} s, major(0.3); can weld = {2: 0.5, 3: 0.5} s; }
robot r2 { at = b; speed = 1 m/s; can grasp = {1: 0.5, 2: 0.5} s; can weld = {0: 0.4, 2: 0.6} s, major(0.2); }
job j1 { move = part; plan { grasp } }
job j2 { at = b; plan { weld } }
job j3 { move = part; plan { grasp } plan { weld } }
precedence j1 -> j3;
"""

#: ``bench/mdp.py``'s model with three jobs (``model_text(3)``)
BENCH3 = """
model bench { tick = 1 s; }
operation grasp, weld;
robot r0 { at = (0, 0); speed = 2 m/s; can grasp = normal(4, 1) s;
           can weld = uniform(2, 6) s, minor(0.1, uniform(1, 2) s), major(0.1); }
robot r1 { at = (2, 0); speed = 2 m/s; can grasp = uniform(2, 6) s; can weld = triangular(2, 3, 6) s; }
robot r2 { at = (4, 0); speed = 2 m/s; can grasp = triangular(2, 3, 6) s; can weld = {2: 0.5, 4: 0.3, 7: 0.2} s; }
job j0 { at = (0, 0); plan { grasp } plan { weld } }
job j1 { at = (3, 0); plan { grasp } plan { weld } }
job j2 { at = (6, 0); plan { grasp } plan { weld } }
precedence j0 -> j2;
"""

#: (model, commit, restarts, states, choices, transitions, structure digest, value)
PINNED = [
    ("block_and_post", "early", "fold", 402, 499, 823, "17ad97c3d52dd47f", 43.3303382246),
    ("block_and_post", "early", "loop", 407, 504, 891, "75e7e0b050b2e561", 43.3303382346),
    ("block_and_post", "ready", "fold", 116, 119, 221, "35a41462b107c7f0", 43.3303382246),
    ("block_and_post", "ready", "loop", 121, 124, 289, "05a7fa35518db0a8", 43.3303382346),
    ("stochastic", "early", "fold", 1698, 2228, 4540, "5aa857b54e8320ca", 9.72292020338),
    ("stochastic", "early", "loop", 518, 704, 1345, "f4ade83757c8f22d", 9.72292023662),
    ("stochastic", "ready", "fold", 832, 922, 2472, "03d2918805ed2155", 10.3057209087),
    ("stochastic", "ready", "loop", 194, 226, 575, "d1fe6a7c69e5573b", 10.3057209416),
    ("zero_attempts", "early", "fold", 1231, 1569, 2891, "f8c7d3e1306adb6c", 7.64285713608),
    ("zero_attempts", "early", "loop", 202, 314, 471, "a0d1dca8025f1152", 8.28571428569),
    ("zero_attempts", "ready", "fold", 977, 1147, 2257, "bea79e254139cc0a", 9.64285713098),
    ("zero_attempts", "ready", "loop", 132, 190, 303, "c37ecb6d2ac3dd06", 10.08),
    ("bench3", "early", "fold", 32463, 45821, 97942, "7c255ae36b77eb26", 7.6574395017),
    ("bench3", "early", "loop", 12739, 18601, 40616, "b0552e591ca807ed", 7.6574395017),
    ("bench3", "ready", "fold", 12402, 14866, 34748, "3a95897980f75a35", 8.60938808265),
    ("bench3", "ready", "loop", 4873, 6173, 14743, "0935c73cc4130751", 8.60938808265),
]


def _model(name: str) -> spdl.Model:
    if name == "block_and_post":
        return spdl.load(ROOT / "examples" / "block_and_post.spd")
    return spdl.loads({"stochastic": STOCHASTIC, "zero_attempts": ZERO_ATTEMPTS, "bench3": BENCH3}[name])


def structure_digest(mdp: Mdp) -> str:
    """The states (interned ids, in order), the matrix's indptr and indices, the row groups and the labels."""
    h = hashlib.sha256()
    h.update(repr(mdp.states).encode())
    for a in (mdp.matrix.indptr, mdp.matrix.indices, mdp.row_groups):
        h.update(np.asarray(a, dtype="<i8").tobytes())
    h.update(repr(mdp.choice_labels).encode())
    return h.hexdigest()[:16]


@pytest.mark.parametrize(("name", "commit", "restarts", "states", "choices", "transitions", "digest", "value"),
                         PINNED, ids=[f"{p[0]}-{p[1]}-{p[2]}" for p in PINNED])
def test_the_mdp_is_the_one_built_before(name, commit, restarts, states, choices, transitions, digest, value):
    mdp = build(_model(name), MdpOptions(commit=commit, restarts=restarts, progress=False), force=True)
    assert (mdp.n_states, mdp.n_choices, mdp.n_transitions) == (states, choices, transitions)
    assert structure_digest(mdp) == digest
    assert solve(mdp).value() == pytest.approx(value, rel=1e-9)


def test_two_outcomes_alike_are_merged_into_one_transition():
    """The zero-time attempt's restart to 0 and continuation at 0 are one successor, their probabilities
    summed: no choice has a column twice, and every choice's probabilities sum to 1."""
    mdp = build(_model("zero_attempts"), MdpOptions(restarts="loop", progress=False))
    m = mdp.matrix
    for c in range(mdp.n_choices):
        cols = m.indices[m.indptr[c]:m.indptr[c + 1]]
        assert len(set(cols.tolist())) == len(cols)
    assert np.allclose(np.asarray(m.sum(axis=1)).ravel(), 1.0)
