"""spdl sweep's value lists and design points."""

from __future__ import annotations

import json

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
    assert lines[0] == "n,d,makespan [s],travel [s],energy [J],robots,status,pareto" and len(lines) == 7
    assert lines[1].startswith("1,1,1,0,0,")
    assert main(["sweep", str(path), "-D", "m=1,2", "--method", "ect"]) == 1
    assert "<-D m>" in capsys.readouterr().err


UNITS = """
model m { unit time = min; unit distance = m; unit energy = kJ; }
param speed = 1 m/s;
operation grasp;
point a { at = (0, 0); }
point b { at = (100, 0); }
robot r { at = a; speed = speed; energy = 500 kJ; travel_energy = 0.013 kJ/m; can grasp = 0.37 min, energy(1.1 kJ); }
job j { at = b; plan { grasp } }
job k { at = a; plan { grasp } }
precedence j -> k;
"""


def test_sweep_prints_the_models_units_rounded(tmp_path, capsys):
    """The table, the CSV and the JSON say the unit the model is written in; the table rounds to 4 significant
    digits, the CSV to 6 (no float noise such as 136.494728681131)."""
    from spdl.cli import main

    path = tmp_path / "m.spd"
    path.write_text(UNITS)
    assert main(["sweep", str(path), "-D", "speed=0.3 m/s,1.3 m/s", "--method", "ect"]) == 0
    table = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(table) if line.startswith("speed"))
    assert table[header].split() == ["speed", "makespan", "[min]", "travel", "[min]", "energy", "[kJ]", "robots",
                                     "status", "pareto"]
    assert table[header + 2].split()[2:5] == ["14", "12", "4.8"]  # 2 x 100 m at 0.3 m/s in whole ticks of a minute; 2.6 + 2.2 kJ
    assert main(["sweep", str(path), "-D", "speed=0.3 m/s", "--method", "ect", "--format", "csv"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "speed,makespan [min],travel [min],energy [kJ],robots,status,pareto"
    assert main(["sweep", str(path), "-D", "speed=0.3 m/s", "--method", "ect", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["units"] == {"makespan": "min", "travel": "min", "energy": "kJ"}


@pytest.mark.parametrize("value, digits, shown", [
    (136.494728681131, 4, "136.5"), (136.494728681131, 6, "136.495"), (4170.0, 4, "4170"), (123456.7, 4, "123457"),
    (0.030612, 4, "0.03061"), (43.0, 4, "43"), (-2.71828, 3, "-2.72"), (0.0, 4, "0"), (None, 4, "-"),
])
def test_significant_digits(value, digits, shown):
    from spdl.cli.common import significant

    assert significant(value, digits) == shown
