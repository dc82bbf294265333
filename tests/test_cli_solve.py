"""``spdl solve``, ``verify``, ``import`` and ``compile --target cpsat``: in process through
``main([...])``, plus one real subprocess run."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import spdl
from spdl import cli
from spdl.scheduling.schedule import Schedule

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"
FT06 = ROOT / "bench" / "data" / "ft06.txt"
MK01 = ROOT / "bench" / "data" / "mk01.fjs"
FAST = ("--time-limit", "1")

#: block_and_post plus a third robot, so that one can be down and the job still staffed
SPARE = """
robot helper {
    type = manipulator;
    at = build;
    speed = 1 m/s;
    can grasp = 5 s;
    can weld = 7 s;
}
"""

#: weld_post cannot be done in 1 s
DEADLINE = EXAMPLE.read_text(encoding="utf-8").replace(
    "job weld_post {\n    affix = seam;\n",
    "job weld_post {\n    affix = seam;\n    deadline = 1 s;\n",
)
assert "deadline = 1 s" in DEADLINE


@pytest.fixture(autouse=True)
def _no_colour_environment(monkeypatch):
    for name in ("NO_COLOR", "FORCE_COLOR"):
        monkeypatch.delenv(name, raising=False)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """block_and_post solved once with CP-SAT, written with -o (shared by the verify tests)."""
    path = tmp_path_factory.mktemp("solved") / "schedule.json"
    code = cli.main(["solve", str(EXAMPLE), "--time-limit", "3", "--format", "json", "-o", str(path)])
    assert code == 0
    return path


# ------------------------------------------------------------------- solve
def test_solve_cpsat_text(capsys):
    code, out, err = run(capsys, "solve", EXAMPLE, "--time-limit", "3")
    assert code == 0, err
    assert re.search(r"^makespan\s+43 s$", out, re.M)
    assert re.search(r"^status\s+optimal$", out, re.M)
    assert re.search(r"^lower bound\s+43$", out, re.M)
    assert re.search(r"^gap\s+0\.0 %$", out, re.M)
    assert re.search(r"^method\s+cpsat$", out, re.M)
    assert "rounded to ticks of 1 s" in out
    # the table: one row per job, in start order, with the robot of each operation
    rows = [line.split()[0] for line in out.splitlines() if line.split() and line.split()[0] in
            ("move_block", "move_post", "weld_post")]
    assert rows == ["move_block", "move_post", "weld_post"]
    assert re.search(r"^weld_post\s+p1\s+grasp=gripper, weld=welder\s+38\s+43$", out, re.M)
    # progress on stderr: each improving solution with its time
    assert re.search(r"^\s*\d+\.\d\d s  makespan 43$", err, re.M)
    assert "Traceback" not in err


def test_solve_cpsat_json(capsys, solved):
    code, out, err = run(capsys, "solve", EXAMPLE, "--time-limit", "3", "--format", "json")
    assert code == 0
    schedule = Schedule.model_validate_json(out)
    assert schedule.makespan == 43 and schedule.status == "optimal" and schedule.method == "cpsat"
    assert "makespan 43" not in err  # no progress lines in json mode
    # -o wrote the same kind of schedule
    assert Schedule.read(solved).makespan == 43


@pytest.mark.parametrize("method", ["greedy", "ect", "random"])
def test_solve_dispatchers(capsys, tmp_path, method):
    path = tmp_path / "s.json"
    code, out, err = run(capsys, "solve", EXAMPLE, "--method", method, "--seed", "7", "-o", path)
    assert code == 0, err
    assert re.search(rf"^method\s+{method}$", out, re.M)
    assert re.search(r"^status\s+heuristic$", out, re.M)
    schedule = Schedule.read(path)
    assert schedule.method == method and schedule.makespan >= 43
    assert run(capsys, "verify", EXAMPLE, path)[0] == 0


def test_solve_duration_and_objective(capsys):
    code, out, _ = run(capsys, "solve", EXAMPLE, "--method", "ect", "--duration", "p90", "--format", "json")
    assert code == 0 and Schedule.model_validate_json(out).duration == "p90"
    code, out, _ = run(capsys, "solve", EXAMPLE, *FAST, "--objective", "makespan,travel", "--format", "json")
    assert code == 0 and Schedule.model_validate_json(out).makespan == 43


@pytest.mark.parametrize("argv", [
    ["--duration", "median"],
    ["--duration", "p100"],
    ["--duration", "p0"],
    ["--time-limit", "0"],
    ["--time-limit", "-3"],
    ["--time-limit", "soon"],
    ["--workers", "0"],
    ["--objective", "speed"],
    ["--method", "magic"],
    ["--gantt", "chart.pdf"],
])
def test_solve_usage_errors(capsys, argv):
    code, out, err = run(capsys, "solve", EXAMPLE, *argv)
    assert code == 2 and out == ""
    assert "error" in err and "Traceback" not in err


def test_solve_model_with_errors(capsys, tmp_path):
    bad = write(tmp_path, "bad.spd", "robot r { speed = 1 m/s; can grasp = 3 s; }\n")
    code, out, err = run(capsys, "solve", bad)
    assert code == 1 and out == ""
    assert "error[E101]" in err and "^^^^^" in err
    code, out, _ = run(capsys, "solve", bad, "--format", "json")
    assert code == 1 and json.loads(out)[0]["code"] == "E101"


def test_solve_infeasible_deadline_shows_the_source(capsys, tmp_path):
    model = write(tmp_path, "late.spd", DEADLINE)
    line = DEADLINE.split("\n").index("    deadline = 1 s;") + 1
    code, out, err = run(capsys, "solve", model, *FAST)
    assert code == 1 and out == ""
    assert "error[E601]: job `weld_post` cannot meet its deadline" in err
    assert f"{line} |     deadline = 1 s;" in err
    assert "^^^" in err and "internal error" not in err
    code, out, _ = run(capsys, "solve", model, *FAST, "--format", "json")
    assert code == 1
    (diagnostic,) = json.loads(out)
    assert diagnostic["code"] == "E601" and diagnostic["line"] == line
    # a dispatcher ignores deadlines: its miss is reported the same way, not as an internal error
    code, _, err = run(capsys, "solve", model, "--method", "greedy")
    assert code == 1 and "error[E601]" in err and "deadline = 1 s;" in err and "internal error" not in err


def test_solve_with_a_robot_down(capsys, tmp_path):
    model = write(tmp_path, "spare.spd", EXAMPLE.read_text(encoding="utf-8") + SPARE)
    state = write(tmp_path, "state.json", json.dumps({"robots": {"welder": {"down": True}}}))
    out_path = tmp_path / "replan.json"
    code, out, err = run(capsys, "solve", model, *FAST, "--state", state, "-o", out_path)
    assert code == 0, err
    schedule = Schedule.read(out_path)
    used = {robot for job in schedule.jobs for robot in job.robots.values()}
    assert len(schedule.jobs) == 3 and "welder" not in used
    assert "welder" not in out
    code, out, _ = run(capsys, "solve", model, "--method", "ect", "--state", state, "--format", "json")
    assert code == 0
    assert "welder" not in {r for j in Schedule.model_validate_json(out).jobs for r in j.robots.values()}
    # verified against the replanned model
    assert run(capsys, "verify", model, out_path, "--state", state)[0] == 0
    # without the snapshot's robot down it is still a valid schedule; with a robot down it is used by none
    assert run(capsys, "verify", model, out_path)[0] == 0


def test_solve_bad_snapshots(capsys, tmp_path):
    unknown = write(tmp_path, "unknown.json", json.dumps({"robots": {"nobody": {"down": True}}}))
    code, _, err = run(capsys, "solve", EXAMPLE, "--method", "ect", "--state", unknown)
    assert code == 1 and "error[E701]" in err and "nobody" in err and "unknown.json" in err
    broken = write(tmp_path, "broken.json", '{"robots": {"welder": {"down": maybe}}}')
    code, _, err = run(capsys, "solve", EXAMPLE, "--method", "ect", "--state", broken)
    assert code == 1 and "error[E701]" in err and "broken.json" in err and "not valid JSON" in err
    fields = write(tmp_path, "fields.json", json.dumps({"robots": {"welder": {"down": "never"}}, "colour": 1}))
    code, _, err = run(capsys, "solve", EXAMPLE, "--method", "ect", "--state", fields)
    assert code == 1 and "robots.welder.down" in err and "colour: unknown field" in err
    assert "Traceback" not in err
    # every robot that can weld is down: no schedule, and the staffing diagnostic says why
    down = write(tmp_path, "down.json", json.dumps({"robots": {"welder": {"down": True}}}))
    code, _, err = run(capsys, "solve", EXAMPLE, *FAST, "--state", down)
    assert code == 1 and "error[E604]" in err and "welder" in err


def test_solve_schedule_failing_verification_is_an_internal_error(capsys, monkeypatch):
    from spdl.scheduling import dispatch

    real = dispatch.dispatch

    def wrong(*args, **kwargs):
        schedule = real(*args, **kwargs)
        schedule.jobs[1].start -= 20
        schedule.jobs[1].end -= 20
        return schedule

    monkeypatch.setattr(dispatch, "dispatch", wrong)
    code, out, err = run(capsys, "solve", EXAMPLE, "--method", "greedy")
    assert code == 3 and out == ""
    assert "internal error" in err and "[precedence]" in err


def test_solve_gantt(capsys, tmp_path):
    if importlib.util.find_spec("matplotlib") is None:
        pytest.skip("matplotlib is not installed")
    chart = tmp_path / "chart.png"
    code, _, err = run(capsys, "solve", EXAMPLE, "--method", "ect", "--gantt", chart)
    assert code == 0, err
    assert chart.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_solve_gantt_without_matplotlib(capsys, tmp_path, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    code, out, err = run(capsys, "solve", EXAMPLE, "--method", "ect", "--gantt", tmp_path / "chart.svg")
    assert code == 1 and out == ""
    assert "needs matplotlib" in err and not (tmp_path / "chart.svg").exists()


# ------------------------------------------------------------------ verify
def test_verify_accepts_a_solved_schedule(capsys, solved):
    code, out, err = run(capsys, "verify", EXAMPLE, solved)
    assert (code, err) == (0, "")
    assert out.startswith("valid") and "makespan 43 s" in out
    code, out, _ = run(capsys, "verify", EXAMPLE, solved, "--format", "json")
    assert code == 0 and json.loads(out) == {"valid": True, "violations": []}


def test_verify_rejects_a_hand_edited_schedule(capsys, tmp_path, solved):
    data = json.loads(solved.read_text(encoding="utf-8"))
    post = next(j for j in data["jobs"] if j["job"] == "move_post")
    post["start"] -= 20  # before move_block ends
    post["end"] -= 20
    weld = next(j for j in data["jobs"] if j["job"] == "weld_post")
    weld["robots"]["weld"] = weld["robots"]["grasp"]  # one robot for both operations
    edited = write(tmp_path, "edited.json", json.dumps(data))
    code, out, err = run(capsys, "verify", EXAMPLE, edited)
    assert code == 1 and err == ""
    assert "[precedence]" in out and "[distinct-robots]" in out
    assert re.search(r"jobs: move_block, move_post; times: 14 s, 4 s", out)
    assert out.splitlines()[-1].endswith("violations")
    code, out, _ = run(capsys, "verify", EXAMPLE, edited, "--format", "json")
    report = json.loads(out)
    assert code == 1 and report["valid"] is False
    rules = {v["rule"] for v in report["violations"]}
    assert {"precedence", "distinct-robots"} <= rules
    assert all(set(v) == {"rule", "message", "jobs", "robots", "times"} for v in report["violations"])


def test_verify_swapped_robot(capsys, tmp_path, solved):
    data = json.loads(solved.read_text(encoding="utf-8"))
    block = next(j for j in data["jobs"] if j["job"] == "move_block")
    block["robots"]["grasp"] = "welder"  # the welder is slower and elsewhere
    code, out, _ = run(capsys, "verify", EXAMPLE, write(tmp_path, "swapped.json", json.dumps(data)))
    assert code == 1 and "invalid [" in out


@pytest.mark.parametrize("text, expected", [
    ('{"status": "optimal",\n "jobs": [}\n', ["not valid JSON", "--> {name}:2:11", '2 |  "jobs": [}']),
    ('{"jobs": [{"job": "x", "plan": "p1", "start": "soon", "end": 1, "robots": {}}], "extra": 1}',
     ["is invalid (3 problems)", "status: Field required", "jobs[0].start: Input should be a valid number",
      "extra: unknown field"]),
    ("[1, 2]", ["is invalid", "the file: Input should be"]),
    ('{"status": "optimal", "tick": 0}', ["tick: must be a positive number"]),
    ('{"status": "optimal", "duration": "median"}', ["duration: must be `mean`"]),
])
def test_verify_malformed_schedule_is_e702(capsys, tmp_path, text, expected):
    path = write(tmp_path, "bad.json", text)
    code, out, err = run(capsys, "verify", EXAMPLE, path)
    assert code == 1 and out == ""
    assert err.startswith(f"error[E702]: schedule {path}")
    for piece in expected:
        assert piece.replace("{name}", str(path)) in err
    assert "Traceback" not in err and "internal error" not in err
    code, out, _ = run(capsys, "verify", EXAMPLE, path, "--format", "json")
    assert code == 1 and json.loads(out)[0]["code"] == "E702"


def test_verify_missing_schedule(capsys, tmp_path):
    code, _, err = run(capsys, "verify", EXAMPLE, tmp_path / "none.json")
    assert code == 1 and "error[E702]: cannot read schedule" in err and "file not found" in err


# ------------------------------------------------------------------ import
def test_import_jsp_and_solve_ft06_to_optimality(capsys, tmp_path):
    code, out, err = run(capsys, "import", "jsp", FT06)
    assert code == 0 and err == ""
    model = spdl.loads(out, "ft06.spd")
    assert len(model.jobs) == 36 and len(model.robots) == 6
    path = tmp_path / "ft06.spd"
    assert run(capsys, "import", "jsp", FT06, "-o", path) == (0, "", "")
    assert path.read_text(encoding="utf-8") == out
    code, out, err = run(capsys, "solve", path, "--time-limit", "10")
    assert code == 0, err
    assert re.search(r"^makespan\s+55 s$", out, re.M)
    assert re.search(r"^status\s+optimal$", out, re.M)
    assert "rounded" not in out  # integer times: nothing to round


def test_import_fjsp(capsys, tmp_path):
    path = tmp_path / "mk01.spd"
    assert run(capsys, "import", "fjsp", MK01, "-o", path, "--name", "brandimarte 1") == (0, "", "")
    model = spdl.load(path)
    assert model.name == "brandimarte_1" and len(model.robots) == 6
    code, out, _ = run(capsys, "solve", path, "--method", "ect", "--format", "json")
    assert code == 0 and Schedule.model_validate_json(out).makespan >= 40


def test_import_malformed_input_shows_the_line(capsys, tmp_path):
    bad = write(tmp_path, "bad.txt", "2 2\n0 3 1 x\n1 2 0 4\n")
    code, out, err = run(capsys, "import", "jsp", bad)
    assert code == 1 and out == ""
    lines = err.splitlines()
    assert lines[0].startswith("error[E801]: expected an integer")
    assert f" --> {bad}:2:7" in lines
    assert "2 | 0 3 1 x" in lines
    assert lines[lines.index("2 | 0 3 1 x") + 1] == "  |       ^"
    code, _, err = run(capsys, "import", "jsp", tmp_path / "none.txt")
    assert code == 1 and "file not found" in err
    assert run(capsys, "import", "xml", bad)[0] == 2


# ----------------------------------------------------------------- compile
@pytest.mark.parametrize("suffix, text", [(".pb", False), (".pbtxt", True)])
def test_compile_cpsat_writes_the_model(capsys, tmp_path, suffix, text):
    path = tmp_path / f"model{suffix}"
    code, out, err = run(capsys, "compile", EXAMPLE, "--target", "cpsat", "-o", path)
    assert code == 0, err
    data = path.read_bytes()
    assert data
    assert data.startswith(b"variables {") == text
    for label in ("variables", "constraints", "horizon", "tick", "durations", "rounding", "jobs"):
        assert re.search(rf"^{label}\s+\S", out, re.M), label
    assert re.search(r"^tick\s+1 s$", out, re.M)
    assert re.search(r"^durations\s+mean", out, re.M)
    assert re.search(r"^rounding\s+durations rounded to ticks of 1 s, by at most 0\.306 s$", out, re.M)
    assert re.search(r"^jobs\s+3$", out, re.M)


def test_compile_cpsat_summary_json_and_options(capsys, tmp_path):
    code, out, _ = run(capsys, "compile", EXAMPLE, "--target", "cpsat", "--duration", "p90", "--format", "json",
                       "-O", "objective=makespan,travel")
    assert code == 0
    summary = json.loads(out)
    assert summary["duration"] == "p90" and summary["jobs"] == 3 and summary["time_unit"] == "s"
    assert summary["objective"] == ["makespan", "travel"] and summary["variables"] > 0
    code, _, err = run(capsys, "compile", EXAMPLE, "--target", "cpsat", "-o", tmp_path / "model.lp")
    assert code == 2 and "`.pb`" in err and not (tmp_path / "model.lp").exists()
    assert run(capsys, "compile", EXAMPLE, "--target", "cpsat", "-O", "colour=red")[0] == 2
    assert run(capsys, "compile", EXAMPLE, "--target", "cpsat", "--duration", "p200")[0] == 2
    assert run(capsys, "compile", EXAMPLE, "--duration", "p90")[0] == 2  # json has no duration option


# -------------------------------------------------------------- subprocess
def test_console_script_solve_and_verify(tmp_path):
    script = Path(sys.executable).with_name("spdl")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "spdl"]
    out_path = tmp_path / "s.json"
    proc = subprocess.run([*command, "solve", str(EXAMPLE), *FAST, "-o", str(out_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert re.search(r"^makespan\s+43 s$", proc.stdout, re.M)
    assert "Traceback" not in proc.stderr
    proc = subprocess.run([*command, "verify", str(EXAMPLE), str(out_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("valid")
