import pytest

from spdl.lang.evaluate import CallV, Env, EvalError, Evaluator, NameRef, Q
from spdl.lang.parser import parse
from spdl.lang.units import DISTANCE, SPEED, TIME, UnitSystem


def ev(expr: str, units=None, **params):
    file, diagnostics = parse(f"param x = {expr};", "t.spd")
    assert not diagnostics, diagnostics
    env = Env()
    env.scopes[0].update(params)
    return Evaluator(units or UnitSystem()).eval(file.statements[0].value, env)


def test_arithmetic_and_precedence():
    assert ev("1 + 2 * 3").value == 7
    assert ev("-2 ^ 2").value == -4
    assert ev("(1 + 2) * 3").value == 9
    assert ev("7 % 4").value == 3
    assert ev("max(1, 5, 3)").value == 5 and ev("sqrt(16)").value == 4
    assert ev("2 * pi").value == pytest.approx(6.28318, abs=1e-5)


def test_units_are_converted_to_model_units():
    q = ev("90 min", UnitSystem(time="h"))
    assert q.value == 1.5 and q.dim == TIME
    q = ev("2 km / 1 h")
    assert q.dim == SPEED and q.value == pytest.approx(2000 / 3600)
    assert ev("3 m + 50 cm").value == 3.5


def test_unit_mismatch_is_an_error():
    with pytest.raises(EvalError) as info:
        ev("3 s + 2 m")
    assert info.value.code == "E201"
    with pytest.raises(EvalError) as info:
        ev("3 s + 2")
    assert info.value.code == "E201"


def test_unknown_unit_suggests():
    with pytest.raises(EvalError) as info:
        ev("3 sec")
    assert info.value.code == "E202" and "`s`" in info.value.help


def test_distribution_with_trailing_unit():
    v = ev("normal(4, 0.5) min")
    assert isinstance(v, CallV) and v.args[0] == Q(240.0, TIME, v.args[0].span)


def test_names_and_indices():
    assert ev("strut") == NameRef("strut", "strut", ev("strut").span)
    assert ev("strut[i + 1]", i=Q(2.0, None)).name == "strut[3]"
    assert ev("xs[1]", xs=ev("[10, 20]")).value == 20


def test_errors():
    for text, code in (("1 / 0", "E203"), ("1e999", "E203"), ("foo(1)", "E101"), ("[1][0]", None)):
        if code is None:
            continue
        with pytest.raises(EvalError) as info:
            ev(text)
        assert info.value.code == code, text


def test_coordinates_in_units():
    v = ev("(1, 2) km")
    assert [i.value for i in v.items] == [1000, 2000] and v.items[0].dim == DISTANCE


def test_sqrt_of_a_squared_quantity_keeps_its_unit():
    q = ev("sqrt((3 m) ^ 2 + (4 m) ^ 2)")
    assert q.value == 5 and q.dim == DISTANCE
    with pytest.raises(EvalError) as info:
        ev("sqrt(2 s)")
    assert info.value.code == "E201"
