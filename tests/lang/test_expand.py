from conftest import BASE, codes

import spdl


def test_loops_generate_indexed_declarations():
    model = spdl.loads(BASE + """
    param n = 4;
    component bar[0] { start = storage; goal = build; }
    for i in 0..n {
        job move[i] { at = (i * 2 m, 0); plan { grasp } }
        if i > 0 { precedence move[i - 1] -> move[i]; }
    }
    job move_bar { move = bar[0]; plan { grasp } }
    """)
    names = [j.name for j in model.jobs]
    assert names[:4] == ["move[0]", "move[1]", "move[2]", "move[3]"]
    assert [(a.source, a.target) for a in model.precedence] == [("move[0]", "move[1]"), ("move[1]", "move[2]"), ("move[2]", "move[3]")]
    assert model.job("move[3]").start.coords == (6.0, 0.0)


def test_inclusive_ranges_and_lists():
    model = spdl.loads(BASE + """
    for r in [a, b] { for k in 1..=2 { job w[r][k] { at = build; plan { weld } } } }
    """)
    assert [j.name for j in model.jobs] == ["w[a][1]", "w[a][2]", "w[b][1]", "w[b][2]"]


def test_include_relative_to_including_file(tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "robots.spd").write_text(BASE)
    (tmp_path / "main.spd").write_text('include "lib/robots.spd";\njob j { at = build; plan { weld } }\n')
    model = spdl.load(tmp_path / "main.spd")
    assert [r.name for r in model.robots] == ["gripper", "welder"]


def test_include_errors(tmp_path):
    (tmp_path / "a.spd").write_text('include "b.spd";\n')
    (tmp_path / "b.spd").write_text('include "a.spd";\n')
    diagnostics = spdl.check(tmp_path / "a.spd")
    assert [d.code for d in diagnostics] == ["E502"]
    assert "a.spd -> b.spd -> a.spd" in diagnostics[0].message
    assert codes('include "nowhere.spd";') == ["E501"]


def test_doc_comments_attach_to_the_next_declaration():
    model = spdl.loads("/// The arm.\n/// Second line.\nrobot arm { can grasp = 1 s; }\noperation grasp;\n"
                       "job j { plan { grasp } }\n")
    assert model.robot("arm").doc == "The arm.\nSecond line."
    assert "W003" in codes("/// dangling\n\nparam x = 1;\n")


def test_unused_parameter_warns():
    assert codes("param unused = 3;") == ["W001"]


def test_huge_ranges_are_refused():
    assert "E205" in codes("for i in 0..100000000000 { param x = i; }")


def test_loop_errors_name_the_iteration():
    (d,) = [d for d in spdl.check(BASE + "for i in 0..3 { job j[i] { at = build; plan { weld } weight = 1 / (i - 1); } }")
            if d.code == "E203"]
    assert "i = 1" in d.notes[0]
