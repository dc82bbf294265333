import pytest

from spdl.lang.units import SPEED, TIME, UnitError, UnitSystem


def test_conversions_to_model_units():
    units = UnitSystem(time="min", distance="km")
    factor, dim = units.convert("m/s")
    assert dim == SPEED and factor == pytest.approx(0.06)
    assert units.convert("h") == (60.0, TIME)
    assert units.convert("W")[0] == pytest.approx(60.0)


def test_custom_units_convert_only_to_themselves():
    units = UnitSystem(time="step", distance="cell")
    assert units.is_custom("time")
    assert units.convert("cell/step") == (1.0, SPEED)
    with pytest.raises(UnitError, match="custom time unit `step`"):
        units.convert("s")


def test_unknown_unit():
    with pytest.raises(UnitError) as info:
        UnitSystem().convert("furlong")
    assert info.value.unknown


def test_describe():
    assert UnitSystem(time="min").describe(SPEED) == "m/min"
