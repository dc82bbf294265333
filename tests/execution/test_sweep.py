"""spdl sweep's value lists and design points."""

from __future__ import annotations

import pytest

from spdl.execution.sweep import Point, design_points, pareto, values_of


def test_value_lists():
    assert values_of("1..4") == ["1", "2", "3", "4"]
    assert values_of("0.5,1,2") == ["0.5", "1", "2"]
    assert values_of("0..1:0.25") == ["0", "0.25", "0.5", "0.75", "1"]
    assert values_of("[1, 2],[3]") == ["[1, 2]", "[3]"]
    with pytest.raises(ValueError):
        values_of("4..1")


def test_design_points_and_pareto():
    points = design_points(["a=1..2", "b=x,y"])
    assert points == [{"a": "1", "b": "x"}, {"a": "1", "b": "y"}, {"a": "2", "b": "x"}, {"a": "2", "b": "y"}]
    front = pareto([Point({}, makespan=10, energy=5), Point({}, makespan=8, energy=9), Point({}, makespan=11, energy=9)])
    assert front == [True, True, False]


def test_cli_sweep_csv(tmp_path, capsys):
    from spdl.cli import main

    path = tmp_path / "m.spd"
    path.write_text("""
model m { unit time = s; }
operation work;
param n = 2;
param d = 3;
robot r { can work = d * 1 s; }
robot q { can work = 4 s; }
for i in 0..n { job j[i] { plan { work } } }
""")
    assert main(["sweep", str(path), "-D", "n=1..3", "-D", "d=1,5", "--method", "ect", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "n,d,makespan,travel,energy,robots,status,pareto" and len(lines) == 7
    assert lines[1].startswith("1,1,1.0,")
    assert main(["sweep", str(path), "-D", "m=1,2", "--method", "ect"]) == 1
    assert "<-D m>" in capsys.readouterr().err
