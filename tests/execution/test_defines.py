"""-D NAME=VALUE: parameter overrides from outside, with located diagnostics."""

from __future__ import annotations

from spdl import api
from spdl.cli import main

TEXT = """
model m { unit time = s; }
operation work;
param n = 2;
param d = 3;
robot r { can work = d * 1 s; }
for i in 0..n { job j[i] { plan { work } } }
"""


def test_an_override_replaces_the_value():
    compilation = api.compile_source(TEXT, "m.spd", params={"n": "4", "d": "5"})
    assert compilation.ok and len(compilation.model.jobs) == 4
    assert compilation.model.robots[0].abilities[0].duration.mean() == 5


def test_bad_overrides_are_located_diagnostics():
    unknown = api.compile_source(TEXT, "m.spd", params={"nn": "4"})
    (d,) = [d for d in unknown.diagnostics if d.is_error]
    assert d.code == "E101" and d.span.file == "<-D nn>" and d.span.column == 7 and "`n`" in d.help
    syntax = api.compile_source(TEXT, "m.spd", params={"n": "(("})
    assert [d.span.file for d in syntax.diagnostics if d.is_error] == ["<-D n>"]
    wrong = api.compile_source(TEXT, "m.spd", params={"n": "2 s"})
    assert any(d.code == "E204" for d in wrong.diagnostics)  # as if written in the file: at the use


def test_cli_define(tmp_path, capsys):
    path = tmp_path / "m.spd"
    path.write_text(TEXT)
    assert main(["check", str(path), "-D", "n=3"]) == 0
    assert main(["check", str(path), "-D", "nn=3"]) == 1
    assert "<-D nn>:1:7" in capsys.readouterr().err
    assert main(["solve", str(path), "-D", "n", "--method", "ect"]) == 2
