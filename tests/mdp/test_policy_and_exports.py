"""Lookups, replanning, the tick/event equivalence, the exports, the CLI and the compile target."""

from __future__ import annotations

import json

import numpy as np
import pytest

import spdl
from spdl.cli import main
from spdl.mdp.export import write
from spdl.mdp.policy import UnknownState
from spdl.semantics.snapshot import InProgress, Snapshot

from .conftest import ROOT, STOCHASTIC, mdp_of

EXAMPLE = ROOT / "examples" / "block_and_post.spd"


@pytest.mark.parametrize("options", [{"commit": "ready"}, {"commit": "early"}, {"restarts": "loop", "commit": "ready"}])
def test_advancing_to_the_next_event_keeps_the_optimal_value(options):
    _, by_event, _ = mdp_of(STOCHASTIC, **options)
    mdp_ticks, by_tick, _ = mdp_of(STOCHASTIC, advance="tick", **options)
    assert by_tick.value() == pytest.approx(by_event.value(), abs=1e-8)
    assert all(mdp_ticks.choice_labels[c][1] == 1 for c in range(mdp_ticks.n_choices)
               if mdp_ticks.choice_labels[c][0] == "advance")


def test_what_now_in_any_reachable_state_is_a_lookup(block_and_post):
    mdp, solution, policy = mdp_of(block_and_post, restarts="loop")
    # every state: its description encodes back to itself, and the policy answers
    for s in range(mdp.n_states):
        assert policy.index(mdp.describe(s)) == s
        assert policy.act(mdp.describe(s))["action"] in ("commit", "advance", "done")
    # after a major failure of the weld (its elapsed ticks back to 0) the answer is a lookup
    restarted = [s for s in range(mdp.n_states) if mdp.describe(s).get("jobs", {}).get("weld_post", {})
                 .get("status") == "running" and 0 in mdp.describe(s)["jobs"]["weld_post"]["progress"]]
    assert restarted and all(policy.value(s) > 0 for s in restarted)
    with pytest.raises(UnknownState):
        policy.index({"clock": 0, "jobs": {"move_block": {"status": "done"}, "move_post": {"status": "done"}},
                      "robots": {"gripper": {"status": "idle", "at": "storage"},
                                 "welder": {"status": "idle", "at": "storage"}}})


def test_snapshots_are_looked_up_or_replanned(block_and_post):
    mdp, solution, policy = mdp_of(block_and_post)
    decisions, how = policy.what_now(Snapshot(time=0))
    assert how == "lookup" and decisions == policy.decisions_by_job()
    # a state the MDP holds: the block is in place, the gripper waits at the build site
    decisions, how = policy.what_now(Snapshot(time=14, done=["move_block"], robots={"gripper": {"at": "build"}}))
    assert how == "lookup" and decisions[0]["action"] == "commit"
    # a job in progress says when it ends, not how long it ran: the remaining problem is built and solved
    decisions, how = policy.what_now(Snapshot(time=14, done=["move_block"],
                                              in_progress=[InProgress(job="move_post", robots=["gripper"], until=30)]))
    assert how == "replanned" and decisions[-1]["action"] == "advance"


def test_policy_decisions_name_job_plan_and_robots(block_and_post):
    _, _, policy = mdp_of(block_and_post)
    first = policy.decisions_by_job()
    assert first[0] == {"action": "commit", "job": "move_block", "plan": "p1", "robots": {"grasp": "gripper"}}
    assert first[-1]["action"] == "advance"


def _read_prism(base):
    """Re-solve the PRISM files with a plain value iteration (an independent reader)."""
    lines = (base.with_suffix(".tra")).read_text().splitlines()
    n, c, t = map(int, lines[0].split())
    trans = [tuple(x.split()) for x in lines[1:]]
    assert len(trans) == t
    rew_lines = (base.with_suffix(".trew")).read_text().splitlines()
    assert tuple(map(int, rew_lines[0].split()[:2])) == (n, c)
    rewards = {(int(s), int(a), int(u)): float(r) for s, a, u, r in (x.split() for x in rew_lines[1:])}
    lab = (base.with_suffix(".lab")).read_text().splitlines()
    assert lab[0] == '0="init" 1="done"'
    marks = {int(x.split(":")[0]): x.split(":")[1].split() for x in lab[1:]}
    init = next(s for s, m in marks.items() if "0" in m)
    done = next(s for s, m in marks.items() if "1" in m)
    choices: dict = {}
    for s, a, u, p in trans:
        choices.setdefault(int(s), {}).setdefault(int(a), []).append((int(u), float(p)))
    assert sum(len(v) for v in choices.values()) == c
    v = np.zeros(n)
    for _ in range(10000):
        new = np.array([0.0 if s == done else min(sum(p * (rewards.get((s, a, u), 0.0) + v[u]) for u, p in succ)
                                                  for a, succ in choices[s].items()) for s in range(n)])
        if np.max(np.abs(new - v)) < 1e-12:
            break
        v = new
    sta = (base.with_suffix(".sta")).read_text().splitlines()
    assert sta[0].startswith("(t,s0,p0,w0,e0_0") and len(sta) == n + 1
    assert (base.with_suffix(".srew")).read_text().split() == [str(n), "0"]
    return v[init]


def test_prism_drn_and_npz_exports(block_and_post, tmp_path):
    mdp, solution, _ = mdp_of(block_and_post, restarts="loop")
    assert write(mdp, tmp_path / "m.tra") == [str(tmp_path / f"m{x}") for x in (".tra", ".trew", ".sta", ".lab", ".srew")]
    assert _read_prism(tmp_path / "m") == pytest.approx(solution.value(), abs=1e-8)
    write(mdp, tmp_path / "m.drn")
    text = (tmp_path / "m.drn").read_text()
    assert "@type: MDP" in text and "@reward_models\ntime\n" in text and "state 0 [0] init\n" in text
    assert f"state {mdp.done} [0] done" in text and f"@nr_states\n{mdp.n_states}\n@nr_choices\n{mdp.n_choices}" in text
    write(mdp, tmp_path / "m.npz", solution)
    data = np.load(tmp_path / "m.npz")
    import scipy.sparse as sp

    matrix = sp.csr_matrix((data["data"], data["indices"], data["indptr"]), shape=tuple(data["shape"]))
    assert (matrix != mdp.matrix).nnz == 0 and (data["row_groups"] == mdp.row_groups).all()
    assert data["label_init"][0] and data["label_done"][mdp.done] and data["values"][0] == solution.value()
    assert data["valuations"].shape == (mdp.n_states, len(data["variables"]))
    assert len({tuple(r) for r in data["valuations"]}) == mdp.n_states  # the valuations name states uniquely


def test_cli_text_and_json(capsys, tmp_path):
    assert main(["mdp", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "states" in out and "expected makespan  43.330338 s" in out and "move_block" in out
    assert main(["mdp", str(EXAMPLE), "--format", "json", "--restarts", "loop", "-o", str(tmp_path / "x.drn")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"states", "choices", "transitions", "value", "policy"} <= set(data)
    assert data["value"] == pytest.approx(43.330338, abs=1e-6) and data["method"] == "value iteration"
    assert data["policy"][0]["job"] == "move_block" and (tmp_path / "x.drn").exists()


def test_cli_state_and_tick(capsys, tmp_path):
    snap = tmp_path / "s.json"
    snap.write_text(json.dumps({"time": 14, "done": ["move_block"], "robots": {"gripper": {"at": "build"}}}))
    assert main(["mdp", str(EXAMPLE), "--state", str(snap), "--tick", "2", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tick"] == 2 and data["value"] > 14


def test_cli_refuses_what_it_cannot_model(capsys, tmp_path):
    path = tmp_path / "d.spd"
    path.write_text("operation a; robot r { can a = 1 s; } job j { deadline = 3 s; plan { a } }")
    assert main(["mdp", str(path)]) == 1
    assert "does not model deadlines (job `j`)" in capsys.readouterr().err
    assert main(["mdp", str(EXAMPLE), "-o", str(tmp_path / "x.txt")]) == 2


@pytest.mark.parametrize("suffix", [".drn", ".tra", ".npz"])
def test_compile_target(capsys, tmp_path, suffix):
    out = tmp_path / f"m{suffix}"
    assert main(["compile", str(EXAMPLE), "--target", "mdp", "-o", str(out), "-O", "restarts=loop"]) == 0
    assert out.exists()


def test_compile_target_to_stdout_and_bad_suffix(capsys, tmp_path):
    assert main(["compile", str(EXAMPLE), "--target", "mdp"]) == 0
    assert capsys.readouterr().out.startswith("// spdl MDP of block_and_post")
    assert main(["compile", str(EXAMPLE), "--target", "mdp", "-o", str(tmp_path / "m.pb")]) == 2
    assert "writes .drn (Storm), .tra (PRISM explicit files) or .npz" in capsys.readouterr().err
    assert main(["compile", str(EXAMPLE), "--target", "mdp", "-O", "commit=later"]) == 2


def test_nothing_to_do_is_worth_zero():
    text = "operation a; robot r { can a = 1 s; } job j { plan { a } } state { j.done = true; }"
    mdp, solution, policy = mdp_of(text)
    assert mdp.n_states == 1 and solution.value() == 0 and policy.act() == {"action": "done"}
    assert spdl.loads(text).jobs[0].name == "j"
