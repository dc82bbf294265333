"""The state-count guard: a model too large is refused fast, naming what makes it large."""

from __future__ import annotations

import time

import pytest

import spdl
from spdl.mdp import MdpOptions, ModelTooLarge
from spdl.mdp.build import Problem, build, estimate

from .conftest import STOCHASTIC, mdp_of

LARGE = "operation weld, grasp;\n" + "\n".join(
    f"robot r{r} {{ at = ({r}, 0); speed = 1 m/s; can weld = normal(40, 8) s; can grasp = uniform(5, 30) s; }}"
    for r in range(4)) + "\n" + "\n".join(f"job j{j} {{ at = ({j % 5}, {j // 5}); plan {{ weld }} plan {{ grasp }} }}"
                                         for j in range(12))


def test_a_too_large_model_is_refused_fast_with_its_contributors():
    model = spdl.loads(LARGE)
    started = time.perf_counter()
    with pytest.raises(ModelTooLarge) as info:
        build(model, MdpOptions(progress=False))
    assert time.perf_counter() - started < 2.0
    message = str(info.value)
    assert "more than --max-states 2,000,000" in message
    assert "job statuses" in message and "12 pending jobs" in message
    assert "elapsed ticks of `j" in message and "robot locations" in message
    assert "--tick" in message and "fewer jobs" in message and "--max-states" in message
    assert info.value.estimate > 2e6


@pytest.mark.parametrize("options", [{}, {"commit": "ready"}, {"restarts": "loop"}, {"advance": "tick"}])
def test_the_bound_is_an_upper_bound(block_and_post, options):
    from spdl.semantics.snapshot import InProgress, Snapshot, apply_snapshot

    busy = apply_snapshot(block_and_post, Snapshot(time=3, in_progress=[InProgress(job="move_block",
                                                                                     robots=["gripper"], until=9)]))
    for model in (block_and_post, spdl.loads(STOCHASTIC), busy):
        mdp, _, _ = mdp_of(model, **options)
        assert mdp.n_states <= estimate(Problem(model, MdpOptions(**options))).states


def test_a_loose_bound_does_not_refuse_a_small_model(block_and_post):
    # the bound (about 4e5 states) exceeds the limit, the probe finishes: built
    mdp, _, _ = mdp_of(block_and_post, max_states=1000)
    assert mdp.n_states < 1000 < mdp.estimate.states


def test_building_never_passes_max_states(block_and_post):
    with pytest.raises(ModelTooLarge) as info:
        build(block_and_post, MdpOptions(max_states=100, progress=False), force=True)
    assert "more than --max-states 100 states" in str(info.value)


def test_the_cli_refuses_with_the_message(tmp_path, capsys):
    from spdl.cli import main

    path = tmp_path / "large.spd"
    path.write_text(LARGE)
    assert main(["mdp", str(path), "--max-states", "50000"]) == 1
    err = capsys.readouterr().err
    assert "error: the MDP" in err and "more than --max-states 50,000" in err and "largest contributors" in err


def test_the_backend_refuses_what_the_mdp_does_not_model_through_accepts():
    from spdl import backends

    model = spdl.loads("operation w;\nrobot r { energy = 5 J; can w = 1 s, energy(1 J); }\n"
                       "job j { deadline = 4 s; plan { w } }\n", "m.spd")
    found = backends.accepts(backends.get("mdp"), model)
    assert [d.code for d in found] == ["E606", "E606"]
    assert all(d.span is not None and d.span.file == "m.spd" for d in found)
    assert "deadlines" in found[0].message and "energy" in found[1].message


def test_a_tick_too_fine_for_the_mdp_is_refused_at_once_with_a_tick_that_fits():
    model = spdl.loads("model m { tick = 1e-9 s; }\noperation w;\nrobot r { can w = 2 s; }\njob j { plan { w } }\n")
    from spdl import backends
    from spdl.mdp.build import MdpError, build

    started = time.perf_counter()
    with pytest.raises(MdpError) as info:
        build(model)
    assert time.perf_counter() - started < 5
    assert "the mdp target holds at most 100,000" in str(info.value) and "larger tick" in str(info.value)
    assert [d.code for d in backends.accepts(backends.get("mdp"), model)] == ["E207"]


def test_a_long_build_off_a_terminal_says_how_far_it_is(monkeypatch, capsys):
    from spdl.mdp import build as mdp_build

    monkeypatch.setattr(mdp_build, "QUIET_SECONDS", 0.0)
    monkeypatch.setattr(mdp_build, "REPORT_EVERY", 0.0)
    monkeypatch.setattr(mdp_build, "QUIET_REPORT_EVERY", 0.0)
    monkeypatch.setattr(mdp_build, "_progress_bar", lambda enabled: None)
    model = spdl.loads("operation w;\nrobot r { can w = uniform(1, 3) s; }\nrobot q { can w = 2 s; }\n"
                       "job a { plan { w } }\njob b { plan { w } }\n")
    mdp_build.build(model, mdp_build.MdpOptions(progress=None))
    assert "building the MDP:" in capsys.readouterr().err
    mdp_build.build(model, mdp_build.MdpOptions(progress=False))
    assert capsys.readouterr().err == ""
