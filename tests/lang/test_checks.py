from conftest import BASE, codes

import spdl
from spdl import ir


def test_precedence_cycle_is_printed_as_a_cycle():
    (d,) = [d for d in spdl.check(BASE + """
    job a { at = build; plan { weld } }
    job b { at = build; plan { weld } }
    job c { at = build; plan { weld } }
    precedence a -> b -> c -> a;
    """) if d.code == "E401"]
    assert d.message == "precedence cycle: a -> b -> c -> a"
    assert len(d.notes) == 3


def test_continuity_checks():
    jobs = BASE + """
    job a { at = build; plan { grasp } }
    job b { at = build; plan { weld } }
    job c { at = build; plan { grasp, weld } }
    """
    assert "E402" in codes(jobs + "continuity a -> c on grasp;")
    assert "E403" in codes(jobs + "precedence a -> b; continuity a -> b on grasp;")
    assert "E404" in codes(jobs.replace("plan { grasp } }", "plan { grasp by gripper } }", 1)
                           .replace("plan { grasp, weld }", "plan { grasp by welder, weld by welder }")
                           + "precedence a -> c; continuity a -> c on grasp;")
    assert "E4" not in "".join(codes(jobs + "precedence a -> c; continuity a -> c on grasp;"))


def test_staffing_needs_distinct_robots():
    assert "E405" in codes(BASE + "job j { at = build; plan { weld, weld } }")
    assert "E405" in codes(BASE + "job j { at = build; plan { weld } robots = [gripper]; }")
    warnings = codes(BASE + "job j { at = build; plan { weld, weld } plan { weld } }")
    assert "W004" in warnings and "E405" not in warnings


def test_affix_warning():
    text = BASE + """
    component c { start = storage; goal = build; }
    joint k { at = build; joins = [c]; }
    job m { move = c; plan { grasp } }
    job f { affix = k; plan { weld } }
    """
    assert "W002" in codes(text)
    assert "W002" not in codes(text + "precedence m -> f;")


def test_checks_run_on_models_built_in_python():
    model = ir.Model(
        operations=[ir.Operation(name="op")],
        robots=[ir.Robot(name="r", abilities=[ir.Ability(operation="op", duration={"kind": "constant", "value": 1})])],
        jobs=[ir.Job(name="a", plans=[ir.Plan(name="p", operations=[ir.PlanOperation(operation="op")] * 2)])],
    )
    (d,) = spdl.validate(model)
    assert d.code == "E405" and d.span is None
