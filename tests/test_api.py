from pathlib import Path

import pytest

import spdl


def test_loads_raises_with_every_diagnostic():
    with pytest.raises(spdl.SpdlError) as info:
        spdl.loads("point p { at = (0, 0); colour = 1; }\njob j { plan { nothing } }\n", filename="x.spd")
    assert {d.code for d in info.value.diagnostics} >= {"E105", "E101"}
    assert str(info.value).startswith("x.spd:")


def test_load_missing_file():
    with pytest.raises(spdl.SpdlError) as info:
        spdl.load("does/not/exist.spd")
    assert info.value.diagnostics[0].code == "E505"  # a file the user named (E501 is an include's)
    assert info.value.diagnostics[0].message == "input file not found: does/not/exist.spd"


def test_check_never_raises_and_accepts_paths(root):
    assert spdl.check(Path(root / "examples" / "block_and_post.spd")) == []
    assert spdl.check(Path("nope.spd"))[0].code == "E505"
    assert spdl.check("job {")[0].code == "E001"


def test_warnings_do_not_stop_loading():
    model = spdl.loads("param unused = 1;\n")
    assert model.jobs == []


def test_json_round_trip(root):
    model = spdl.load(root / "examples" / "block_and_post.spd")
    again = spdl.Model.model_validate_json(model.model_dump_json())
    assert again.model_dump() == model.model_dump()
    assert "jobs" in spdl.Model.model_json_schema()["properties"]


def test_distance_and_travel_semantics():
    model = spdl.loads("""
    model m { metric = manhattan; }
    point a { at = (0, 0); }
    point b { at = (3, 4); }
    point c { at = (1, 1); }
    distance a <-> c = 10 m;
    operation op;
    robot r { at = a; speed = 2 m/s; reach = 1 m; can op = 1 s; }
    job j1 { at = b; plan { op } }
    job j2 { at = c; plan { op } }
    """)
    a, b, c = (spdl.ir.Location(point=p.name, coords=p.location) for p in model.points)
    assert model.distance(a, b) == 7 and model.distance(a, c) == 10 and model.distance(c, a) == 10
    assert model.travel_time(model.robot("r"), a, b) == 3  # (7 - reach 1) / 2


# ------------------------------------------------------------ every command as a function
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "block_and_post.spd"


def test_solve_and_verify():
    model = spdl.load(EXAMPLE)
    schedule = spdl.solve(model, "ect", seed=3, duration="p90")
    assert schedule.method == "ect" and schedule.duration == "p90" and spdl.verify(model, schedule) == []
    seen = []
    best = spdl.solve(EXAMPLE, time_limit=3, on_solution=lambda s, v: seen.append(v))
    assert best.makespan == 43 and best.status == "optimal" and seen
    with pytest.raises(spdl.ArgumentError, match="unknown method `magic`"):
        spdl.solve(model, "magic")
    with pytest.raises(spdl.ArgumentError, match="duration"):
        spdl.solve(model, "ect", duration="median")


def test_solve_reports_progress_with_phases_and_bounds():
    events = []
    schedule = spdl.solve(EXAMPLE, time_limit=3, on_progress=events.append)
    phases = [e.phase for e in events]
    assert phases[0] == "compile" and phases[-1] == "done"
    last = events[-1]
    assert last.objective == schedule.objective and last.bound == schedule.lower_bound and last.gap == 0.0
    assert all(a.elapsed <= b.elapsed for a, b in zip(events, events[1:], strict=False))
    assert spdl.solve(EXAMPLE, "ect", on_progress=events.append).makespan  # a method without phases ignores it


def test_solve_from_a_state_and_a_scenario_without_jobs(root):
    model = spdl.load(EXAMPLE)
    snapshot = {"time": 5, "done": ["move_block"]}
    schedule = spdl.solve(model, "ect", state=snapshot)
    assert schedule.time == 5 and "move_block" not in schedule.by_job()
    with pytest.raises(spdl.StateError):
        spdl.solve(model, "ect", state={"robots": {"nobody": {"down": True}}})
    with pytest.raises(spdl.SpdlError) as info:
        spdl.solve(root / "examples" / "paper_rl.spd", "ect")
    assert info.value.diagnostics[0].code == "E606" and "sample_project" in info.value.diagnostics[0].help


def test_compile_mdp_and_schema():
    model = spdl.load(EXAMPLE)
    assert spdl.compile(model, "json", {"indent": 0}) == model.model_dump_json()
    assert spdl.compile(model, "json", ["indent=0"]) == model.model_dump_json()
    result = spdl.mdp(model)
    assert result.summary["value"] == pytest.approx(result.solution.value(result.mdp.init))
    assert result.summary["policy"] and result.written == []
    assert spdl.schema("schedule")["title"] == "Schedule" and spdl.schema()["title"] == "Model"


def test_mdp_is_both_the_package_and_the_function():
    import spdl.mdp.build  # noqa: F401  (importing the subpackage must not hide the function)

    assert callable(spdl.mdp) and spdl.mdp.MdpOptions is spdl.mdp.build.MdpOptions


def test_simulate():
    (stats,) = spdl.simulate(EXAMPLE, ["ect"], 2, durations="mean")
    assert stats.policy == "ect" and len(stats.makespans) == 2
    with pytest.raises(spdl.ArgumentError, match="unknown policy"):
        spdl.simulate(EXAMPLE, ["nope"], 1)
    with pytest.raises(spdl.ArgumentError):
        spdl.simulate(EXAMPLE, ["ect"], 1, query="sometimes")


def test_import_spdl_stays_light():
    import subprocess
    import sys

    code = "import spdl, sys; print(sorted(m for m in ('ortools', 'gymnasium', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert out.strip() == "[]"


def test_a_seed_out_of_range_is_an_argument_error():
    model = spdl.load("examples/block_and_post.spd")
    for seed in (-1, 2**31):
        with pytest.raises(spdl.ArgumentError, match="seed"):
            spdl.solve(model, seed=seed)
