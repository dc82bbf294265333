"""The files the command line writes: a user's file is never lost. Every write is atomic (a failed one
leaves the old file as it was), an output that is an input is refused, the MDP's PRISM export does not
replace files it was not named unless asked, and a full standard output is a one-line error."""

from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from spdl.cli import common, main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"
JSP = ROOT / "bench" / "data" / "ft06.txt"
OLD = "the old content\n"
SPDL = [sys.executable, "-m", "spdl"]


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.spd").write_text(EXAMPLE.read_text(encoding="utf-8"), encoding="utf-8")
    return tmp_path


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob(".spdl-write-*")]


def full_disk(monkeypatch) -> None:
    """Every flush to disk fails as on a full disk (after the data was written to the temporary)."""
    def no_space(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(common.os, "fsync", no_space)


# ------------------------------------------------------------ atomic writes
#: every option that writes a file, with the file it writes (created beforehand with OLD in it)
WRITES = [
    (["compile", "m.spd", "-o"], "out.json"),
    (["compile", "m.spd", "-t", "cpsat", "-o"], "out.pb"),
    (["graph", "m.spd", "-o"], "out.dot"),
    (["schema", "-o"], "out.json"),
    (["solve", "m.spd", "-m", "ect", "-o"], "out.json"),
    (["solve", "m.spd", "-m", "ect", "--log"], "out.jsonl"),
    (["solve", "m.spd", "-m", "ect", "--gantt"], "out.png"),
    (["solve", "m.spd", "-m", "ect", "--map"], "out.svg"),
    (["import", "jsp", JSP, "-o"], "out.spd"),
    (["mdp", "m.spd", "-o"], "out.drn"),
    (["mdp", "m.spd", "-o"], "out.npz"),
    (["compile", "m.spd", "-t", "mdp", "-o"], "out.drn"),
    (["execute", "m.spd", "-p", "ect", "-n", "2", "--plot"], "out.png"),
    (["sweep", "m.spd", "-D", "n=1", "--method", "ect", "--plot"], "out.png"),
]


@pytest.mark.parametrize("argv, name", WRITES, ids=[f"{a[0]} {a[-1]} {n}" for a, n in WRITES])
def test_a_write_that_fails_leaves_the_old_file(capsys, here, monkeypatch, argv, name):
    if argv[0] == "sweep":  # a model with a parameter to sweep
        text = (here / "m.spd").read_text(encoding="utf-8")
        (here / "m.spd").write_text("param n = 1;\n" + text, encoding="utf-8")
    target = here / name
    target.write_text(OLD, encoding="utf-8")
    full_disk(monkeypatch)
    code, _, err = run(capsys, *argv, name)
    assert code == 1, err
    assert f"error: cannot write {name}: No space left on device" in err.splitlines()
    assert "Traceback" not in err
    assert target.read_text(encoding="utf-8") == OLD
    assert leftovers(here) == []


@pytest.mark.parametrize("argv, name", WRITES, ids=[f"{a[0]} {a[-1]} {n}" for a, n in WRITES])
def test_a_write_that_succeeds_replaces_the_file_and_keeps_its_mode(capsys, here, argv, name):
    if argv[0] == "sweep":
        text = (here / "m.spd").read_text(encoding="utf-8")
        (here / "m.spd").write_text("param n = 1;\n" + text, encoding="utf-8")
    target = here / name
    target.write_text(OLD, encoding="utf-8")
    target.chmod(0o640)
    code, _, err = run(capsys, *argv, name)
    assert code == 0, err
    assert target.read_bytes() != OLD.encode()
    assert target.stat().st_mode & 0o777 == 0o640
    assert leftovers(here) == []


def test_fmt_under_a_file_size_limit_leaves_the_model_whole(tmp_path):
    """The reproduction of the issue: a 3,000-job file, a write cut off at 20,000 bytes (RLIMIT_FSIZE)."""
    model = tmp_path / "m.spd"
    jobs = "".join(f"job j{i} {{ plan {{ grasp }} }}\n" for i in range(3000))
    text = "operation grasp; robot r { can grasp = 1 s; }\n" + jobs
    model.write_text(text, encoding="utf-8")
    assert len(text) > 80_000

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    done = subprocess.run([*SPDL, "fmt", str(model)], capture_output=True, text=True, timeout=60,
                          preexec_fn=limit, cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    assert f"error: cannot write {model}: File too large" in done.stderr.splitlines()
    assert "Traceback" not in done.stderr
    assert model.read_text(encoding="utf-8") == text
    assert leftovers(tmp_path) == []
    done = subprocess.run([*SPDL, "fmt", str(model)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 0 and model.read_text(encoding="utf-8") != text  # without the limit it is formatted


def test_fmt_keeps_the_mode_and_a_symbolic_link(capsys, tmp_path):
    real = tmp_path / "real.spd"
    real.write_text("operation grasp;robot r{can grasp=1 s;}\n", encoding="utf-8")
    real.chmod(0o600)
    link = tmp_path / "link.spd"
    link.symlink_to(real)
    code, out, err = run(capsys, "fmt", link)
    assert code == 0, err and "reformatted" in out
    assert link.is_symlink() and real.stat().st_mode & 0o777 == 0o600
    assert "robot r {" in real.read_text(encoding="utf-8")


def test_a_device_is_written_directly(capsys, here):
    assert run(capsys, "compile", "m.spd", "-o", os.devnull)[0] == 0
    assert Path(os.devnull).exists() and not Path(os.devnull).is_file()


def test_the_atomic_helper_removes_its_temporary_when_the_block_fails(tmp_path):
    target = tmp_path / "x.txt"
    target.write_text(OLD)
    with pytest.raises(RuntimeError), common.atomic_output(str(target)) as staged:
        Path(staged.path).write_text("half")
        raise RuntimeError("stop")
    assert target.read_text() == OLD and leftovers(tmp_path) == []
    common.write_file(str(target), "new\n")
    assert target.read_text() == "new\n" and leftovers(tmp_path) == []


# ------------------------------------------------------- output == input
@pytest.mark.parametrize("argv, option, given", [
    (["compile", "m.spd", "-o", "m.spd"], "-o", "m.spd"),
    (["compile", "m.spd", "-o", "./m.spd"], "-o", "./m.spd"),
    (["compile", "m.spd", "-o", "link.spd"], "-o", "link.spd"),
    (["compile", "m.spd", "-o", "hard.spd"], "-o", "hard.spd"),
    (["graph", "m.spd", "-o", "m.spd"], "-o", "m.spd"),
    (["solve", "m.spd", "--log", "m.spd"], "--log", "m.spd"),
    (["solve", "m.spd", "-m", "ect", "--gantt", "link.spd"], "--gantt", "link.spd"),
    (["import", "jsp", "ft.spd", "-o", "ft.spd"], "-o", "ft.spd"),
    (["execute", "m.spd", "--plot", "m.spd"], "--plot", "m.spd"),
    (["mdp", "m.spd", "-o", "m.spd"], "-o", "m.spd"),
])
def test_an_output_that_is_an_input_is_refused(capsys, here, argv, option, given):
    (here / "link.spd").symlink_to(here / "m.spd")
    os.link(here / "m.spd", here / "hard.spd")
    (here / "ft.spd").write_text(JSP.read_text(encoding="utf-8"), encoding="utf-8")
    before = {p.name: p.read_bytes() for p in here.iterdir()}
    code, out, err = run(capsys, *argv)
    assert code == 2, err
    assert err.splitlines()[-1].startswith(f"error: {option} {given} would replace the input ")
    assert {p.name: p.read_bytes() for p in here.iterdir()} == before


def test_a_schedule_written_over_its_snapshot_is_refused(capsys, here):
    snapshot = here / "s.json"
    snapshot.write_text(json.dumps({"time": 3}), encoding="utf-8")
    code, _, err = run(capsys, "solve", "m.spd", "--method", "ect", "--state", "s.json", "-o", "s.json")
    assert code == 2
    assert "error: -o s.json would replace the snapshot s.json (--state)" in err
    assert json.loads(snapshot.read_text(encoding="utf-8")) == {"time": 3}


def test_an_output_that_is_an_included_file_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ops.spd").write_text("operation grasp;\n", encoding="utf-8")
    (tmp_path / "m.spd").write_text('include "ops.spd";\nrobot r { can grasp = 1 s; }\njob j { plan { grasp } }\n',
                                    encoding="utf-8")
    code, _, err = run(capsys, "compile", "m.spd", "-o", "ops.spd")
    assert code == 2 and "error: -o ops.spd would replace the included file ops.spd" in err
    assert (tmp_path / "ops.spd").read_text(encoding="utf-8") == "operation grasp;\n"


def test_two_outputs_that_are_one_file_are_refused(capsys, here):
    code, _, err = run(capsys, "solve", "m.spd", "-m", "ect", "--gantt", "a.png", "--map", "./a.png")
    assert code == 2 and "--gantt a.png and --map ./a.png are the same file" in err


# ------------------------------------------------------- the MDP's files
PRISM = ("x.tra", "x.trew", "x.sta", "x.lab", "x.srew")


@pytest.mark.parametrize("command", [["mdp", "m.spd"], ["compile", "m.spd", "-t", "mdp"]])
def test_the_prism_export_lists_its_files_and_replaces_none_it_was_not_named(capsys, here, command):
    code, out, err = run(capsys, *command, "-o", "x.tra")
    assert code == 0, err
    listed = out + err
    assert all(name in listed for name in PRISM)
    for name in PRISM[1:]:
        (here / name).write_text(OLD, encoding="utf-8")
    (here / "x.tra").write_text(OLD, encoding="utf-8")
    code, out, err = run(capsys, *command, "-o", "x.tra")
    assert code == 2 and out == ""
    assert "error: x.tra comes with x.trew, x.sta, x.lab, x.srew, which already exist" in err
    assert "--overwrite" in err
    assert all((here / n).read_text(encoding="utf-8") == OLD for n in PRISM)
    code, out, err = run(capsys, *command, "-o", "x.tra", "--overwrite")
    assert code == 0, err
    assert all((here / n).read_text(encoding="utf-8") != OLD for n in PRISM)
    assert leftovers(here) == []


def test_mdp_lists_the_written_files_in_json(capsys, here):
    code, out, _ = run(capsys, "mdp", "m.spd", "-o", "x.tra", "--format", "json")
    written = json.loads(out)["written"]
    assert code == 0 and written[0] == "x.tra" and sorted(written) == sorted(PRISM)


def test_a_single_file_export_replaces_its_own_file(capsys, here):
    (here / "x.drn").write_text(OLD, encoding="utf-8")
    assert run(capsys, "mdp", "m.spd", "-o", "x.drn")[0] == 0
    assert (here / "x.drn").read_text(encoding="utf-8").startswith("// spdl MDP")


# ----------------------------------------------------- standard output
needs_dev_full = pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")


@needs_dev_full
@pytest.mark.parametrize("argv", [["compile", EXAMPLE], ["check", "--format", "json", EXAMPLE], ["schema"],
                                  ["solve", EXAMPLE, "--method", "ect"]])
def test_a_full_standard_output_is_a_one_line_error(argv):
    with open("/dev/full", "w") as full:
        done = subprocess.run([*SPDL, *map(str, argv)], stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    assert done.returncode == 1
    assert done.stderr == "error: cannot write to standard output: No space left on device\n"


def test_a_closed_pipe_stays_quiet():
    reader = subprocess.Popen([*SPDL, "compile", str(ROOT / "examples" / "truss.spd")], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE)
    assert reader.stdout is not None and reader.stderr is not None
    reader.stdout.read(10)
    reader.stdout.close()
    err = reader.stderr.read()
    assert reader.wait(timeout=60) in (0, 1) and err == b""


def test_a_log_that_fails_during_the_solve_leaves_the_old_log(tmp_path):
    """A write that fails inside the solver's callback is reported when the solve ends, not lost."""
    log = tmp_path / "solve.jsonl"
    log.write_text(OLD, encoding="utf-8")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (100, 100))

    done = subprocess.run([*SPDL, "solve", str(EXAMPLE), "--time-limit", "1", "--log", str(log)], capture_output=True,
                          text=True, timeout=60, preexec_fn=limit, cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    assert f"error: cannot write {log}: File too large" in done.stderr.splitlines()
    assert "Traceback" not in done.stderr
    assert log.read_text(encoding="utf-8") == OLD and leftovers(tmp_path) == []
