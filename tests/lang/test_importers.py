"""Benchmark importers: OR-Library job shops and Brandimarte flexible job shops as .spd models."""

from __future__ import annotations

from pathlib import Path

import pytest
from ortools.sat.python import cp_model

import spdl
from spdl.diagnostics import SpdlError
from spdl.lang.importers import import_file, import_fjsp, import_jsp, read_fjsp, read_jsp

DATA = Path(__file__).resolve().parents[2] / "bench" / "data"

# file, jobs (spdl jobs = benchmark operations), robots, benchmark jobs, known optimum
BENCHMARKS = [
    ("ft06.txt", 36, 6, 6, 55),
    ("la01.txt", 50, 5, 10, 666),
    ("mk01.fjs", 55, 6, 10, 40),
]


def numbers(path) -> list[int]:
    """The integers of a benchmark file after its comment lines (an independent reading)."""
    lines = [line for line in path.read_text().splitlines() if line.strip() and not line.lstrip().startswith("#")]
    return [int(float(t)) for line in lines for t in line.split()]


def file_times(path) -> list[int]:
    """Every processing time in the file (per machine alternative for .fjs)."""
    values = numbers(path)
    if path.suffix == ".fjs":
        n, body = values[0], values[3:]
        times, i = [], 0
        for _ in range(n):
            k, i = body[i], i + 1
            for _ in range(k):
                c, i = body[i], i + 1
                times += body[i + 1 : i + 2 * c : 2]
                i += 2 * c
        assert i == len(body)
        return times
    return values[2:][1::2]


def model_times(model: spdl.Model) -> list[float]:
    return [a.duration.value for r in model.robots for a in r.abilities]


def optimum(model: spdl.Model, time_limit: float = 60.0) -> int:
    """An independent minimal CP-SAT reading of the model as a (flexible) job shop: the optimal makespan."""
    m = cp_model.CpModel()
    horizon = int(sum(max(a.duration.value for r in model.robots for a in r.abilities if a.operation == op.name)
                      for op in model.operations))
    start, end, per_robot = {}, {}, {r.name: [] for r in model.robots}
    for job in model.jobs:
        (plan,) = job.plans
        (op,) = plan.operations
        start[job.name] = s = m.new_int_var(0, horizon, f"s_{job.name}")
        end[job.name] = e = m.new_int_var(0, horizon, f"e_{job.name}")
        choices = []
        for robot in model.robots:
            ability = robot.ability(op.operation)
            if ability is None:
                continue
            present = m.new_bool_var(f"{job.name}_{robot.name}")
            d = int(ability.duration.value)
            per_robot[robot.name].append(m.new_optional_interval_var(s, d, e, present, f"i_{job.name}_{robot.name}"))
            choices.append(present)
        m.add_exactly_one(choices)
    for intervals in per_robot.values():
        m.add_no_overlap(intervals)
    for arc in model.precedence:
        m.add(start[arc.target] >= end[arc.source])
    makespan = m.new_int_var(0, horizon, "makespan")
    m.add_max_equality(makespan, list(end.values()))
    m.minimize(makespan)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = time_limit
    solver.parameters.num_workers = 2
    assert solver.solve(m) == cp_model.OPTIMAL
    return int(solver.objective_value)


@pytest.mark.parametrize(("file", "jobs", "robots", "chains", "best"), BENCHMARKS)
def test_benchmark_imports_cleanly(file, jobs, robots, chains, best):
    path = DATA / file
    text = import_file(path)
    result = spdl.compile_source(text, f"{file}.spd")
    assert result.diagnostics == []
    model = result.model
    assert model.name == path.stem
    assert model.units.time == "s"
    assert len(model.jobs) == jobs
    assert len(model.robots) == robots
    assert len(model.operations) == jobs  # one operation per benchmark operation, all used
    assert len(model.precedence) == jobs - chains
    assert not model.points and not model.components and all(r.speed is None for r in model.robots)
    assert sorted(model_times(model)) == sorted(file_times(path))
    assert sum(model_times(model)) == sum(file_times(path))
    assert spdl.format_source(text) == text  # already in the canonical layout


@pytest.mark.parametrize(("file", "jobs", "robots", "chains", "best"), BENCHMARKS)
def test_makespan_is_the_benchmarks(file, jobs, robots, chains, best):
    model = spdl.loads(import_file(DATA / file))
    assert optimum(model) == best


def test_file_counts():
    ft06 = read_jsp((DATA / "ft06.txt").read_text(), "ft06")
    assert (len(ft06.jobs), len(ft06.machines), ft06.operations) == (6, 6, 36)
    assert ft06.jobs[0][:2] == [[(2, 1)], [(0, 3)]]
    la01 = read_jsp((DATA / "la01.txt").read_text(), "la01")
    assert (len(la01.jobs), len(la01.machines), la01.operations) == (10, 5, 50)
    assert [alt[0] for alt in la01.jobs[0]] == [(1, 21), (0, 53), (4, 95), (3, 55), (2, 34)]
    mk01 = read_fjsp((DATA / "mk01.fjs").read_text(), "mk01")
    assert (len(mk01.jobs), mk01.machines, mk01.operations) == (10, [1, 2, 3, 4, 5, 6], 55)
    assert [len(job) for job in mk01.jobs] == [6, 5, 5, 5, 6, 6, 5, 5, 6, 6]
    assert mk01.jobs[0][0] == [(1, 5), (3, 4)]
    assert "known optimum makespan 55" in ft06.comments[0]


def test_tiny_job_shop_by_hand():
    text = import_jsp("2 2\n0 3 1 2\n1 4 0 1\n", "tiny")
    assert text == """\
// Imported from the job-shop benchmark tiny by spdl.lang.importers:
// 2 jobs, 2 machines, 4 operations.
// Job j's o-th operation is job `jj_oo` (type "jobj") running operation `tj_o`; machine i is robot `mi`
// (machines numbered from 0 as in the file).
model tiny {
    unit time = s;
}

operation t1_1, t1_2;
operation t2_1, t2_2;

robot m0 {
    can t1_1 = 3;
    can t2_2 = 1;
}
robot m1 {
    can t1_2 = 2;
    can t2_1 = 4;
}

job j1_o1 {
    type = "job1";
    plan { t1_1 }
}
job j1_o2 {
    type = "job1";
    plan { t1_2 }
}
job j2_o1 {
    type = "job2";
    plan { t2_1 }
}
job j2_o2 {
    type = "job2";
    plan { t2_2 }
}

precedence j1_o1 -> j1_o2;
precedence j2_o1 -> j2_o2;
"""
    model = spdl.loads(text)
    assert [(a.source, a.target) for a in model.precedence] == [("j1_o1", "j1_o2"), ("j2_o1", "j2_o2")]
    assert model.robot("m1").ability("t2_1").duration.value == 4
    assert model.job("j2_o2").type == "job2"
    # job 1 on m0 [0, 3) then m1 [4, 6); job 2 on m1 [0, 4) then m0 [4, 5): 6 is optimal (m1's load)
    assert optimum(model) == 6


def test_tiny_flexible_job_shop_by_hand():
    # job 1: one operation on machine 1 (5) or 2 (2); job 2: machine 2 (3), then machine 1 (1)
    text = import_fjsp("2 2 1.33\n1 2 1 5 2 2\n2 1 2 3 1 1 1\n", "tiny")
    model = spdl.loads(text)
    assert [j.name for j in model.jobs] == ["j1_o1", "j2_o1", "j2_o2"]
    assert {r.name: {a.operation: a.duration.value for a in r.abilities} for r in model.robots} == {
        "m1": {"t1_1": 5, "t2_2": 1},
        "m2": {"t1_1": 2, "t2_1": 3},
    }
    assert [(a.source, a.target) for a in model.precedence] == [("j2_o1", "j2_o2")]
    assert "robot m1 {\n    can t1_1 = 5;\n    can t2_2 = 1;\n}" in text
    assert "job j1_o1 {\n    type = \"job1\";\n    plan { t1_1 }\n}" in text
    # j1 on m2 after j2_o1 ends at 5, or on m1 [0, 5): makespan 5
    assert optimum(model) == 5


def test_or_library_wrappers_are_skipped():
    body = (DATA / "ft06.txt").read_text().splitlines()[1:]
    wrapped = "\n".join([
        " +++++++++++++++++++++++++++++",
        " ",
        " instance ft06",
        " ",
        " +++++++++++++++++++++++++++++",
        " Fisher and Thompson 6x6 instance, alternate name (mt06)",
        *[" " + line for line in body],
        " +++++++++++++++++++++++++++++",
        " instance ft10",
        " +++++++++++++++++++++++++++++",
        " 10 10",
        " 0 29 1 78 2  9 3 36 4 49 5 11 6 62 7 56 8 44 9 21",
    ]) + "\n"
    text = import_jsp(wrapped, "ft06")
    assert "// source: instance ft06" in text
    assert "// source: Fisher and Thompson 6x6 instance, alternate name (mt06)" in text
    assert spdl.loads(text).model_dump() == spdl.loads(import_file(DATA / "ft06.txt")).model_dump()


def test_names_are_made_valid():
    assert "model i10x10 {" in import_jsp("1 1\n0 1\n", "10x10")
    assert "model model_ {" in import_jsp("1 1\n0 1\n", "model")
    assert "model la_01 {" in import_jsp("1 1\n0 1\n", "la-01")
    spdl.loads(import_jsp("1 1\n0 1\n", "10x10"))  # a single operation: no chain, still clean
    assert spdl.check(import_jsp("1 1\n0 1\n", "job")) == []


def error(call) -> tuple[int, int, str]:
    with pytest.raises(SpdlError) as info:
        call()
    (d,) = info.value.diagnostics
    assert d.code == "E801"
    assert d.span.file == "bench.txt"
    return d.span.line, d.span.column, d.message


def jsp(text: str):
    return lambda: import_jsp(text, "b", "bench.txt")


def fjsp(text: str):
    return lambda: import_fjsp(text, "b", "bench.txt")


FT06 = (DATA / "ft06.txt").read_text()


def test_truncated_job_shop():
    truncated = "\n".join(FT06.splitlines()[:-1]) + "\n"  # the header comment, `6 6`, five of six jobs
    line, column, message = error(jsp(truncated))
    assert (line, column) == (7, len(FT06.splitlines()[6]) + 1)  # at the end of the last line
    assert "ends after 5 of 6 jobs" in message
    assert error(jsp("# nothing here\n"))[:2] == (1, len("# nothing here") + 1)
    assert "no `<jobs> <machines>` line" in error(jsp(""))[2]


def test_non_integer():
    bad = FT06.replace("1  8  2  5", "1  8  2  x", 1)
    line, column, message = error(jsp(bad))
    assert (line, column) == (4, 10)
    assert "expected an integer" in message and "`x`" in message
    assert error(jsp("2 2\n0 3 1 2.5\n1 4 0 1\n"))[:2] == (2, 7)
    assert error(jsp("2 two\n"))[:2] == (1, 3)


def test_machine_out_of_range():
    line, column, message = error(jsp("2 2\n0 3 1 2\n1 4 2 1\n"))
    assert (line, column) == (3, 5)
    assert "machine" in message and "between 0 and 1" in message and "found 2" in message
    assert error(jsp("2 2\n0 3 -1 2\n1 4 0 1\n"))[:2] == (2, 5)
    assert "must be at least 0" in error(jsp("2 2\n0 3 1 -2\n1 4 0 1\n"))[2]


def test_wrong_counts():
    short = error(jsp("2 2\n0 3 1\n1 4 0 1\n"))
    assert short[:2] == (2, 6) and "3 numbers, expected 4" in short[2]
    long = error(jsp("2 2\n0 3 1 2 0 4\n1 4 0 1\n"))
    assert long[:2] == (2, 9) and "6 numbers, expected 4" in long[2]
    extra = error(jsp("2 2\n0 3 1 2\n1 4 0 1\n0 1 1 1\n"))
    assert extra[:2] == (4, 1) and "more job lines than the 2 jobs" in extra[2]
    header = error(jsp("2 2 7\n0 3 1 2\n1 4 0 1\n"))
    assert header[:2] == (1, 5) and "found 3 numbers" in header[2]
    assert error(jsp("2\n0 3 1 2\n"))[:2] == (1, 2)
    assert "at least 1" in error(jsp("0 2\n"))[2]
    wrapper = error(jsp("2 2\n0 3 1 2\n+++\n"))
    assert wrapper[:2] == (3, 1) and "expected the line of job 2 of 2" in wrapper[2]


def test_flexible_job_shop_errors():
    ok = "2 2 1.5\n1 2 1 5 2 2\n2 1 2 3 1 1 1\n"
    import_fjsp(ok, "b", "bench.txt")
    zero = error(fjsp(ok.replace("1 2 1 5 2 2", "1 2 0 5 2 2")))  # machines are numbered from 1
    assert zero[:2] == (2, 5) and "between 1 and 2" in zero[2]
    high = error(fjsp(ok.replace("2 1 2 3 1 1 1", "2 1 3 3 1 1 1")))
    assert high[:2] == (3, 5) and "found 3" in high[2]
    cut = error(fjsp("2 2\n1 2 1 5 2\n2 1 2 3 1 1 1\n"))
    assert cut[:2] == (2, 10) and "ends early" in cut[2] and "time" in cut[2]
    extra = error(fjsp("2 2\n1 2 1 5 2 2 9\n2 1 2 3 1 1 1\n"))
    assert extra[:2] == (2, 13) and "more numbers than its 1 operation need" in extra[2]
    twice = error(fjsp("2 2\n1 2 1 5 1 2\n2 1 2 3 1 1 1\n"))
    assert twice[:2] == (2, 9) and "listed twice" in twice[2]
    none = error(fjsp("2 2\n1 0\n2 1 2 3 1 1 1\n"))
    assert none[:2] == (2, 3) and "between 1 and 2" in none[2]
    truncated = error(fjsp("# c\n2 2\n1 1 1 5\n"))
    assert truncated[:2] == (3, 8) and "ends after 1 of 2 jobs" in truncated[2]
    real = (DATA / "mk01.fjs").read_text().replace("5 1 2 6 1 3", "5 1 2 6 1 3.5", 1)
    assert error(fjsp(real))[:2] == (4, 11)
    header = error(fjsp("2 2 1.5 4\n"))
    assert header[:2] == (1, 9)
    assert error(fjsp("2 2 avg\n"))[:2] == (1, 5)
