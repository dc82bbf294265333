"""The command line's arguments: a misspelt option gets the subcommand's usage and a did-you-mean, no
option may be abbreviated, every option says what it does, and -D/--include-path are only where a
model is read."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from spdl.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"
#: the commands that read no model, so take neither -D nor --include-path
NO_MODEL = {"schema", "import", "fmt", "lsp"}


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_command_is_walked():
    assert {"check", "fmt", "schema", "graph", "compile", "solve", "verify", "import", "simulate", "execute",
            "sweep", "mdp", "lsp"} <= set(commands())


# ------------------------------------------------------------ did you mean
@pytest.mark.parametrize("argv, wrong, meant", [
    (["solve", EXAMPLE, "--time-limt", "5"], "--time-limt", "--time-limit"),
    (["solve", EXAMPLE, "--time-limt=5"], "--time-limt", "--time-limit"),
    (["compile", EXAMPLE, "--taget", "json"], "--taget", "--target"),
    (["execute", EXAMPLE, "--polcy", "ect"], "--polcy", "--policy"),
    (["mdp", EXAMPLE, "--max-state", "10"], "--max-state", "--max-states"),
])
def test_a_misspelt_option_gets_the_commands_usage_and_a_suggestion(capsys, argv, wrong, meant):
    command = argv[0]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith(f"usage: spdl {command} ")
    assert f"spdl {command}: error: unknown option `{wrong}`; did you mean `{meant}`?" in err
    assert f"(see `spdl {command} --help`)" in err
    assert "unrecognized arguments" not in err


def test_an_unknown_option_with_nothing_close_says_only_that(capsys):
    code, _, err = run(capsys, "check", EXAMPLE, "--zzzzzz")
    assert code == 2 and "unknown option `--zzzzzz`\n" in err and "did you mean" not in err


def test_an_extra_argument_is_named(capsys):
    code, _, err = run(capsys, "graph", EXAMPLE, "second.spd")
    assert code == 2 and "spdl graph: error: unexpected argument `second.spd`" in err


def test_a_misspelt_command_gets_a_suggestion(capsys):
    code, _, err = run(capsys, "slove", EXAMPLE)
    assert code == 2 and "unknown command `slove`; did you mean `solve`?" in err


# --------------------------------------------------------- no abbreviations
def test_no_parser_takes_abbreviations():
    assert build_parser().allow_abbrev is False
    for name, parser in commands().items():
        assert parser.allow_abbrev is False, name


@pytest.mark.parametrize("argv, abbreviated, meant", [
    (["solve", EXAMPLE, "--method", "ect", "--gant", "x.png"], "--gant", "--gantt"),
    (["solve", EXAMPLE, "--time", "1"], "--time", "--time-limit"),
    (["compile", EXAMPLE, "--tar", "json"], "--tar", "--target"),
    (["check", EXAMPLE, "--form", "json"], "--form", "--format"),
])
def test_an_abbreviation_is_refused_not_taken(capsys, tmp_path, monkeypatch, argv, abbreviated, meant):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert f"unknown option `{abbreviated}`" in err and f"did you mean `{meant}`?" in err
    assert not (tmp_path / "x.png").exists()


# ------------------------------------------------------------------- help
def test_every_option_of_every_command_has_a_help_text():
    missing = []
    for name, parser in {"spdl": build_parser(), **commands()}.items():
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                continue
            if not action.help or action.help == argparse.SUPPRESS or not action.help.strip():
                missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert missing == []


def test_sweep_seed_and_format_say_what_they_do(capsys):
    code, out, _ = run(capsys, "sweep", "--help")
    assert code == 0
    assert "csv (one row per point)" in out and "the seed of each point's solve" in out


# ------------------------------------------------------------- -D scoping
def test_define_and_include_path_only_where_a_model_is_read():
    for name, parser in commands().items():
        options = {s for a in parser._actions for s in a.option_strings}
        if name in NO_MODEL:
            assert not options & {"-D", "--define", "--include-path"}, name
        else:
            assert {"-D", "--define", "--include-path"} <= options, name


@pytest.mark.parametrize("argv", [["schema", "-D", "n=1"], ["import", "jsp", "x.txt", "--include-path", "."],
                                  ["fmt", EXAMPLE, "-D", "n=1"], ["lsp", "-D", "n=1"]])
def test_define_on_a_command_that_reads_no_model_is_a_usage_error(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert "reads no model" in err and f"spdl {argv[0]}: error: unknown option" in err


def test_color_is_still_taken_by_every_command():
    for name, parser in commands().items():
        assert "--color" in {s for a in parser._actions for s in a.option_strings}, name


# ------------------------------------------------------------------- docs
def test_the_docs_name_no_execute_option_that_does_not_exist():
    """docs/uncertainty.md wrote `--overdue` as if `spdl execute` took it."""
    import re

    options = {s for a in commands()["execute"]._actions for s in a.option_strings}
    text = (ROOT / "docs" / "uncertainty.md").read_text(encoding="utf-8")
    written = set(re.findall(r"`(--[a-z][a-z-]*)", text))
    others = {s for p in commands().values() for a in p._actions for s in a.option_strings}
    assert "--overdue" not in written
    assert written <= others | options, written - others
