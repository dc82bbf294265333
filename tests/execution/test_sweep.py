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
