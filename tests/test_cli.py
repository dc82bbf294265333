"""The command line: in-process through ``main([...])``, plus a few real subprocess runs."""

from __future__ import annotations

import io
import json
import os
import random
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import spdl
from spdl import cli
from spdl.diagnostics import Diagnostic, Span, SpdlError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"
BAD = "robot r { speed = 1 m/s; can grasp = 3 s; }\n"
WARNS = "param unused = 3;\noperation grasp;\nrobot r { can grasp = 1 s; }\njob j { plan { grasp } }\n"
SYNTAX = "robot r {\n"


@pytest.fixture(autouse=True)
def _no_colour_environment(monkeypatch):
    """Colour decisions must not depend on the environment the tests run in."""
    for name in ("NO_COLOR", "FORCE_COLOR"):
        monkeypatch.delenv(name, raising=False)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.fixture
def stdin(monkeypatch):
    def feed(text: str | bytes):
        data = text.encode("utf-8") if isinstance(text, str) else text
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data), encoding="utf-8"))

    return feed


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ------------------------------------------------------------------ general
def test_version(capsys):
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"spdl {spdl.__version__}"


@pytest.mark.parametrize("command", [[], ["check"], ["fmt"], ["compile"], ["schema"], ["graph"], ["solve"], ["verify"],
                                     ["import"]])
def test_help(capsys, command):
    code, out, _ = run(capsys, *command, "--help")
    assert code == 0
    assert out.startswith("usage: spdl")


@pytest.mark.parametrize("argv", [
    [],
    ["frobnicate"],
    ["check"],
    ["check", "x.spd", "--format", "xml"],
    ["compile"],
    ["graph"],
    ["schema", "extra"],
    ["--color", "sometimes", "check", "x.spd"],
])
def test_usage_errors_exit_2(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert "usage: spdl" in err


# -------------------------------------------------------------------- check
def test_check_clean_file_says_so_in_one_line(capsys, tmp_path):
    assert run(capsys, "check", str(EXAMPLE)) == (0, "", "1 file checked: no errors\n")
    warns = write(tmp_path, "w.spd", WARNS)
    code, out, err = run(capsys, "check", str(EXAMPLE), warns)
    assert (code, out) == (0, "") and err.splitlines()[-1] == "2 files checked: no errors, 1 warning"
    assert "\n1 warning\n" not in err  # one summary line, not two
    code, out, err = run(capsys, "check", "--format", "json", str(EXAMPLE))
    assert (code, err) == (0, "") and json.loads(out) == []  # machine formats: no summary line


def test_check_error_shows_caret_under_the_span(capsys, in_tmp):
    write(in_tmp, "bad.spd", BAD)
    code, out, err = run(capsys, "check", "bad.spd")
    assert code == 1 and out == ""
    lines = err.splitlines()
    assert lines[0] == "error[E101]: unknown operation `grasp`"
    assert lines[1] == " --> bad.spd:1:30"
    source_row = lines.index("1 | " + BAD.strip())
    carets = lines[source_row + 1]
    assert carets == "  | " + " " * 29 + "^^^^^"
    assert lines[source_row][carets.index("^") :].startswith("grasp")
    assert lines[-1] == "1 error"
    assert "\x1b[" not in err  # not a terminal: no colour


def test_check_color_always(capsys, in_tmp):
    write(in_tmp, "bad.spd", BAD)
    code, _, err = run(capsys, "--color", "always", "check", "bad.spd")
    assert code == 1 and "\x1b[" in err


def test_color_option_after_the_command(capsys, in_tmp):
    write(in_tmp, "bad.spd", BAD)
    assert "\x1b[" in run(capsys, "check", "bad.spd", "--color", "always")[2]
    assert "\x1b[" not in run(capsys, "--color", "always", "check", "bad.spd", "--color", "never")[2]


def test_check_warnings_only_exit_0(capsys, tmp_path):
    code, out, err = run(capsys, "check", write(tmp_path, "w.spd", WARNS))
    assert code == 0 and out == ""
    assert "warning[W001]" in err
    assert err.splitlines()[-1] == "1 file checked: no errors, 1 warning"


def test_check_missing_file(capsys, tmp_path):
    missing = str(tmp_path / "nope.spd")
    code, out, err = run(capsys, "check", missing)
    assert code == 1
    assert err.splitlines()[0] == f"error[E505]: input file not found: {missing}"
    assert err.splitlines()[1] == f"  = help: paths are relative to the current folder, {Path.cwd()}"


def test_check_missing_file_suggests_a_close_name(capsys, tmp_path):
    write(tmp_path, "truss.spd", "")
    code, _, err = run(capsys, "check", str(tmp_path / "trus.spd"))
    assert code == 1 and f"error[E505]: input file not found: {tmp_path / 'trus.spd'}" in err
    assert f"= help: did you mean {tmp_path / 'truss.spd'}?" in err


def test_check_directory_and_binary(capsys, tmp_path):
    binary = tmp_path / "bin.spd"
    binary.write_bytes(b"operation a;\n\xff\xfe")
    code, _, err = run(capsys, "check", str(tmp_path), str(binary))
    assert code == 1
    assert f"cannot read {tmp_path}: it is a directory" in err
    assert "not UTF-8 text (invalid byte on line 2)" in err
    assert "internal error" not in err


def test_check_bom_is_ignored(capsys, tmp_path):
    path = tmp_path / "bom.spd"
    path.write_bytes(b"\xef\xbb\xbf" + EXAMPLE.read_bytes())
    assert run(capsys, "check", str(path))[0] == 0


def test_check_json_several_files_one_flat_list(capsys, tmp_path):
    bad = write(tmp_path, "bad.spd", BAD)
    warns = write(tmp_path, "w.spd", WARNS)
    missing = str(tmp_path / "missing.spd")
    code, out, err = run(capsys, "check", "--format", "json", bad, str(EXAMPLE), warns, missing)
    assert code == 1 and err == ""
    data = json.loads(out)
    assert [d["code"] for d in data] == ["E101", "W001", "E505"]
    assert data[0] == {"code": "E101", "severity": "error", "message": "unknown operation `grasp`",
                       "file": bad, "line": 1, "column": 30, "end_line": 1, "end_column": 35,
                       "notes": [], "help": "declare it: `operation grasp;`"}
    assert data[2]["message"] == f"input file not found: {missing}" and data[2]["file"] is None


def test_check_json_clean_is_an_empty_list(capsys):
    code, out, _ = run(capsys, "check", "--format", "json", str(EXAMPLE))
    assert code == 0 and json.loads(out) == []


def test_check_sarif(capsys, tmp_path):
    bad = write(tmp_path, "bad.spd", BAD)
    code, out, err = run(capsys, "check", "--format", "sarif", bad)
    assert code == 1 and err == ""
    log = json.loads(out)
    assert log["version"] == "2.1.0"
    (result,) = log["runs"][0]["results"]
    assert result["ruleId"] == "E101" and result["level"] == "error"
    region = result["locations"][0]["physicalLocation"]["region"]
    assert region == {"startLine": 1, "startColumn": 30, "endLine": 1, "endColumn": 35}


def test_check_github(capsys, in_tmp):
    write(in_tmp, "bad.spd", BAD)
    write(in_tmp, "w.spd", WARNS)
    code, out, _ = run(capsys, "check", "--format", "github", "bad.spd", "w.spd")
    assert code == 1
    lines = out.splitlines()
    assert lines[0].startswith("::error file=bad.spd,line=1,col=30,endLine=1,endColumn=34,title=E101::unknown operation")
    assert lines[1].startswith("::warning file=w.spd,line=1,")
    assert all(re.fullmatch(r"::(error|warning) [^:]*::.*", line) for line in lines)


def test_check_stdin(capsys, stdin):
    stdin(BAD)
    code, _, err = run(capsys, "check", "-")
    assert code == 1
    assert " --> <stdin>:1:30" in err
    assert "1 | " + BAD.strip() in err


def test_check_stdin_json(capsys, stdin):
    stdin(EXAMPLE.read_text(encoding="utf-8"))
    assert run(capsys, "check", "--format", "json", "-") == (0, "[]\n", "")


def test_check_stdin_only_once(capsys, stdin):
    stdin("")
    code, _, err = run(capsys, "check", "-", "-")
    assert code == 2 and "only once" in err


def test_check_includes_show_the_included_source(capsys, tmp_path):
    write(tmp_path, "part.spd", "robot r { can grasp = 3 s; }\n")
    main = write(tmp_path, "main.spd", 'include "part.spd";\n')
    code, _, err = run(capsys, "check", main)
    assert code == 1
    assert "part.spd:1:15" in err
    assert "1 | robot r { can grasp = 3 s; }" in err


@pytest.mark.parametrize("bad", sorted((ROOT / "examples" / "bad").glob("*.spd")), ids=lambda p: p.name)
def test_check_every_bad_example(capsys, bad):
    code, _, err = run(capsys, "check", str(bad))
    expected = 0 if bad.name.startswith("W") else 1
    assert code == expected, err
    assert bad.name[:4] in err
    assert "internal error" not in err and "Traceback" not in err


@pytest.mark.parametrize("seed", range(4))
def test_check_random_input_exits_0_or_1_in_every_format(capsys, stdin, seed):
    rng = random.Random(seed)
    pieces = [*EXAMPLE.read_text(encoding="utf-8").split(), "{", "}", "[", "]", "(", ")", ";", "->", "\"", "/*",
              "%", ":", ",", "\t", "\n", "\r\n", "\x1b[31m", "漢", "\x00", "strut[3]", "1e999", "for i in 0..3 {"]
    for _ in range(40):
        text = " ".join(rng.choice(pieces) for _ in range(rng.randint(0, 60)))
        for fmt in ("text", "json", "sarif", "github"):
            stdin(text)
            code, out, err = run(capsys, "check", "--format", fmt, "-")
            assert code in (0, 1), err
            assert "Traceback" not in out + err and "internal error" not in err
            if fmt in ("json", "sarif"):
                json.loads(out)
            if fmt == "github":
                assert all(line.startswith(("::error ", "::warning ")) for line in out.splitlines())


# ------------------------------------------------------------------ compile
def test_compile_json_to_stdout(capsys):
    code, out, err = run(capsys, "compile", str(EXAMPLE), "--target", "json")
    assert code == 0 and err == ""
    assert out == spdl.load(EXAMPLE).model_dump_json(indent=2) + "\n"


def test_compile_defaults_to_json_and_writes_a_file(capsys, tmp_path):
    out_path = tmp_path / "model.json"
    code, out, _ = run(capsys, "compile", str(EXAMPLE), "-o", str(out_path))
    assert code == 0 and out == ""
    assert json.loads(out_path.read_text(encoding="utf-8"))["name"] == "block_and_post"


def test_compile_options(capsys):
    code, out, _ = run(capsys, "compile", str(EXAMPLE), "-O", "indent=0")
    assert code == 0 and out.count("\n") == 1
    code, _, err = run(capsys, "compile", str(EXAMPLE), "-O", "colour=red")
    assert code == 2 and "no option `colour`" in err
    code, _, err = run(capsys, "compile", str(EXAMPLE), "-O", "indent")
    assert code == 2 and "KEY=VALUE" in err


def test_compile_stdin(capsys, stdin):
    stdin(EXAMPLE.read_text(encoding="utf-8"))
    code, out, _ = run(capsys, "compile", "-")
    assert code == 0 and json.loads(out)["name"] == "block_and_post"


def test_compile_errors_write_nothing(capsys, tmp_path):
    out_path = tmp_path / "out.json"
    code, out, err = run(capsys, "compile", write(tmp_path, "bad.spd", BAD), "-o", str(out_path))
    assert code == 1 and out == ""
    assert "error[E101]" in err
    assert not out_path.exists()


def test_compile_warnings_are_shown_and_compiled(capsys, tmp_path):
    code, out, err = run(capsys, "compile", write(tmp_path, "w.spd", WARNS))
    assert code == 0 and json.loads(out)["jobs"][0]["name"] == "j"
    assert "warning[W001]" in err


def test_compile_unknown_target(capsys, tmp_path):
    # the target is checked before the model: a bad file does not hide the usage error
    code, _, err = run(capsys, "compile", write(tmp_path, "bad.spd", BAD), "--target", "jsno")
    assert code == 2
    assert "unknown target `jsno`; did you mean `json`?" in err and "available targets: json" in err
    assert "E101" not in err


def test_compile_unwritable_output(capsys, tmp_path):
    code, out, err = run(capsys, "compile", str(EXAMPLE), "-o", str(tmp_path / "no" / "such" / "dir.json"))
    assert code == 1 and out == ""
    assert err.startswith("error: cannot write")


def test_compile_missing_file(capsys):
    code, _, err = run(capsys, "compile", "definitely-missing.spd")
    assert code == 1 and "file not found: definitely-missing.spd" in err


# ------------------------------------------------------------ schema, graph
def test_schema(capsys, tmp_path):
    code, out, err = run(capsys, "schema")
    assert code == 0 and err == ""
    schema = json.loads(out)
    assert "jobs" in schema["properties"]
    assert schema == spdl.Model.model_json_schema()
    path = tmp_path / "schema.json"
    assert run(capsys, "schema", "-o", str(path)) == (0, "", "")
    assert json.loads(path.read_text(encoding="utf-8")) == schema


def test_graph(capsys, tmp_path):
    code, out, err = run(capsys, "graph", str(EXAMPLE))
    assert code == 0 and err == ""
    assert out.startswith('digraph "block_and_post" {')
    assert re.search(r'^\s*"move_post" -> "weld_post" \[.*color=blue.*label="grasp"\];$', out, re.M)
    path = tmp_path / "g.dot"
    assert run(capsys, "graph", str(EXAMPLE), "-o", str(path)) == (0, "", "")
    assert path.read_text(encoding="utf-8") == out


def test_graph_of_a_bad_model(capsys, tmp_path):
    cycle = "operation a;\nrobot r { can a = 1 s; }\njob x { plan { a } }\njob y { plan { a } }\nprecedence x -> y -> x;\n"
    code, out, err = run(capsys, "graph", write(tmp_path, "c.spd", cycle))
    assert code == 1 and out == ""
    assert "error[E401]" in err


# --------------------------------------------------------- failure handling
def test_internal_errors_are_reported_without_traceback(capsys, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(spdl.api, "compile_source", boom)
    code, out, err = run(capsys, "check", str(EXAMPLE))
    assert code == 3
    assert err == "internal error: RuntimeError: boom (please report this)\n"
    assert "Traceback" not in out + err


def test_spdl_error_from_a_command_is_rendered(capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise SpdlError([Diagnostic("E101", "unknown thing", Span("t.spd", 1, 1, 1, 2))])

    monkeypatch.setattr(spdl.api, "compile_source", refuse)
    code, _, err = run(capsys, "check", str(EXAMPLE))
    assert code == 1 and err.startswith("error[E101]: unknown thing")


def test_broken_pipe_and_interrupt_are_quiet(capsys, monkeypatch):
    def pipe(args):
        raise BrokenPipeError

    def interrupt(args):
        raise KeyboardInterrupt

    from spdl.cli import check as check_commands

    monkeypatch.setattr(check_commands, "cmd_schema", pipe)
    assert run(capsys, "schema") == (1, "", "")
    monkeypatch.setattr(check_commands, "cmd_schema", interrupt)
    assert run(capsys, "schema") == (130, "", "")


def test_plugin_load_errors_are_warnings(capsys, monkeypatch):
    from spdl import backends

    monkeypatch.setattr(backends, "load_errors", lambda: [backends.LoadError("quantum", "x.y:Z", "ImportError: no x")])
    code, _, err = run(capsys, "compile", str(EXAMPLE), "--target", "quantum")
    assert code == 2
    assert "warning: cannot load backend plugin `quantum` (x.y:Z): ImportError: no x" in err


# ---------------------------------------------------------------------- fmt
def fake_formatter(monkeypatch):
    """A stand-in for spdl.lang.format: collapses runs of spaces; `!!` is a syntax error."""

    def format_source(text: str, filename: str = "<input>") -> str:
        if "!!" in text:
            line = text[: text.index("!!")].count("\n") + 1
            raise SpdlError([Diagnostic("E001", "unexpected `!`", Span(filename, line, 1, line, 3))])
        return "\n".join(" ".join(line.split()) for line in text.strip().splitlines()) + "\n"

    module = types.ModuleType("spdl.lang.format")
    module.format_source = format_source
    monkeypatch.setitem(sys.modules, "spdl.lang.format", module)


def test_fmt_without_a_formatter(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "spdl.lang.format", None)  # import spdl.lang.format fails
    code, _, err = run(capsys, "fmt", write(tmp_path, "a.spd", "x"))
    assert code == 2 and "`spdl fmt` is not available" in err


def test_fmt_rewrites_changed_files_only(capsys, monkeypatch, tmp_path):
    fake_formatter(monkeypatch)
    messy = write(tmp_path, "messy.spd", "operation   grasp;\n")
    tidy = write(tmp_path, "tidy.spd", "operation grasp;\n")
    before = os.stat(tidy).st_mtime_ns
    code, out, err = run(capsys, "fmt", messy, tidy)
    assert code == 0
    assert out == f"reformatted {messy}\n"
    assert err == "1 file reformatted, 1 file left unchanged\n"
    assert Path(messy).read_text(encoding="utf-8") == "operation grasp;\n"
    assert os.stat(tidy).st_mtime_ns == before


def test_fmt_check(capsys, monkeypatch, tmp_path):
    fake_formatter(monkeypatch)
    messy = write(tmp_path, "messy.spd", "operation   grasp;\n")
    tidy = write(tmp_path, "tidy.spd", "operation grasp;\n")
    code, out, err = run(capsys, "fmt", "--check", messy, tidy)
    assert code == 1
    assert out == f"would reformat {messy}\n"
    assert "1 file would be reformatted, 1 file already formatted" in err
    assert Path(messy).read_text(encoding="utf-8") == "operation   grasp;\n"
    assert run(capsys, "fmt", "--check", tidy)[0] == 0


def test_fmt_stdin_to_stdout(capsys, monkeypatch, stdin):
    fake_formatter(monkeypatch)
    stdin("operation   grasp;\n")
    assert run(capsys, "fmt", "-") == (0, "operation grasp;\n", "")
    stdin("operation   grasp;\n")
    code, out, _ = run(capsys, "fmt", "--check", "-")
    assert code == 1 and out == "would reformat <stdin>\n"


def test_fmt_syntax_error_and_missing_file(capsys, monkeypatch, tmp_path):
    fake_formatter(monkeypatch)
    broken = write(tmp_path, "broken.spd", "operation a;\n!! oops\n")
    code, out, err = run(capsys, "fmt", broken, str(tmp_path / "missing.spd"))
    assert code == 1 and out == ""
    assert "error[E001]: unexpected `!`" in err
    assert "2 | !! oops" in err and "  | ^^" in err
    assert "file not found" in err
    assert Path(broken).read_text(encoding="utf-8") == "operation a;\n!! oops\n"


def _real_formatter():
    try:
        from spdl.lang.format import format_source
    except ImportError:
        pytest.skip("spdl.lang.format is not there yet")
    return format_source


def test_fmt_real_formatter_in_place_and_check(capsys, tmp_path):
    format_source = _real_formatter()
    text = EXAMPLE.read_text(encoding="utf-8")
    messy_text = text.replace("operation grasp, weld;", "operation   grasp ,weld ;").replace("{ ", "{   ")
    expected = format_source(messy_text, "messy.spd")
    messy = write(tmp_path, "messy.spd", messy_text)
    code, _, _ = run(capsys, "fmt", "--check", messy)
    assert code == (1 if expected != messy_text else 0)
    assert run(capsys, "fmt", messy)[0] == 0
    assert Path(messy).read_text(encoding="utf-8") == expected
    assert run(capsys, "fmt", "--check", messy)[0] == 0  # formatting is idempotent


def test_fmt_real_formatter_syntax_error(capsys, tmp_path):
    _real_formatter()
    code, _, err = run(capsys, "fmt", write(tmp_path, "bad.spd", SYNTAX))
    assert code == 1
    assert "error[E001]" in err and "internal error" not in err


def test_fmt_real_formatter_stdin(capsys, stdin):
    format_source = _real_formatter()
    text = EXAMPLE.read_text(encoding="utf-8")
    stdin(text)
    code, out, _ = run(capsys, "fmt", "-")
    assert code == 0 and out == format_source(text, "<stdin>")


# --------------------------------------------------------------- subprocess
def spdl_command() -> list[str]:
    script = Path(sys.executable).with_name("spdl")
    return [str(script)] if script.exists() else [sys.executable, "-m", "spdl"]


def test_console_script_check(tmp_path):
    bad = write(tmp_path, "bad.spd", BAD)
    proc = subprocess.run([*spdl_command(), "check", bad], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stdout == ""
    assert "^^^^^" in proc.stderr and "Traceback" not in proc.stderr
    ok = subprocess.run([*spdl_command(), "check", str(EXAMPLE)], capture_output=True, text=True, timeout=120)
    assert (ok.returncode, ok.stdout, ok.stderr) == (0, "", "1 file checked: no errors\n")


def test_python_dash_m(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "spdl", "--version"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == f"spdl {spdl.__version__}"
    proc = subprocess.run([sys.executable, "-m", "spdl", "compile", str(EXAMPLE), "--target", "jsn"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "`jsn`" in proc.stderr and "Traceback" not in proc.stderr


def test_broken_pipe_is_quiet_for_real():
    proc = subprocess.Popen([*spdl_command(), "schema"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before anything is written (like `spdl schema | true`)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 1
    assert err == ""
