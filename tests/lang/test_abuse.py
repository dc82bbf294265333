"""Abuse suite: every hostile or absurd input is refused fast and clearly by the front end.

Each input runs in a subprocess under ``RLIMIT_AS`` = 1 GiB with a hard timeout:
through the CLI (``python -m spdl check --format json FILE``: exit 0, 1 or 2, never
3, no traceback, the expected code in the JSON) and through the API (``spdl.check``
timed inside the subprocess, after the parser is built, in CPU seconds so a busy
shared machine does not count against the 5 s). The fixed corpus is ``tests/corpus/*.spd``, each file naming the code it must
produce on its first line (``// expect: E207``); inputs too large to ship (a
megabyte name, a 20 MB file, a 1,000-file include chain, FIFOs, symbolic links) are
made here in a temporary folder. Include confinement is tested in process too.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import spdl
from spdl.diagnostics import CODES

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "corpus"
GiB = 2**30
#: seconds the front end may take on one input (measured inside the subprocess)
SECONDS = 5.0
#: wall-clock limit of one subprocess: start-up on a busy machine included
HARD_TIMEOUT = 30.0

CASES = sorted(CORPUS.glob("*.spd"))

_DRIVER = textwrap.dedent("""
    import json, sys, time
    from pathlib import Path
    import spdl
    spdl.check("")  # build the parser first: its one-time cost is not the input's
    start = time.process_time()
    diagnostics = spdl.check(Path(sys.argv[1]))
    print(json.dumps({"seconds": time.process_time() - start, "codes": [d.code for d in diagnostics],
                      "text": " ".join(str(d) + " " + " ".join(d.notes) + " " + (d.help or "") for d in diagnostics)}))
""")


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (GiB, GiB))


def _run(args: list[str], cwd: Path, env: dict[str, str] | None = None) -> tuple[subprocess.CompletedProcess, float]:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=HARD_TIMEOUT,
                          preexec_fn=_limit, env={**os.environ, **(env or {})}, stdin=subprocess.DEVNULL)
    return proc, time.perf_counter() - start


def cli(path: Path | str, cwd: Path = ROOT, env: dict[str, str] | None = None) -> list[str]:
    """Codes from `spdl check --format json`; asserts a clean exit."""
    proc, _ = _run(["-m", "spdl", "check", "--format", "json", str(path)], cwd, env)
    assert proc.returncode in (0, 1, 2), (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr[-2000:]
    return [d["code"] for d in json.loads(proc.stdout)]


def api(path: Path | str, cwd: Path = ROOT, env: dict[str, str] | None = None) -> dict:
    """``spdl.check(Path(path))`` in a limited subprocess: its codes, diagnostics text and seconds."""
    proc, _ = _run(["-c", _DRIVER, str(path)], cwd, env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["seconds"] < SECONDS, result
    assert all(code in CODES for code in result["codes"]), result["codes"]
    return result


def _expected(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode()
    assert first.startswith("// expect: "), path.name
    return first.removeprefix("// expect: ").strip()


# ---------------------------------------------------------------- the fixed corpus


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_corpus_cli(path: Path):
    assert _expected(path) in cli(path.relative_to(ROOT))


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_corpus_api(path: Path):
    result = api(path.relative_to(ROOT))
    assert _expected(path) in result["codes"]
    assert "SECRET" not in result["text"] and "root:" not in result["text"]


def test_misspelled_parameter_is_an_unknown_name_with_a_suggestion():
    [d] = [d for d in spdl.check(CORPUS / "misspelled_parameter.spd") if d.is_error]
    assert (d.code, d.message, d.help) == ("E101", "unknown name `ba_yangle`", "did you mean `bay_angle`?")


def test_a_missing_include_is_reported_once_without_follow_ons():
    errors = [d for d in spdl.check(CORPUS / "missing_include.spd") if d.is_error]
    assert [d.code for d in errors] == ["E501"]
    assert any("not reported" in note for note in errors[0].notes)


def test_a_backend_can_ask_for_a_tighter_range():
    from spdl.lang.limits import tick_range_problems

    model = spdl.load(ROOT / "examples" / "block_and_post.spd")
    assert tick_range_problems(model) == []
    assert {d.code for d in tick_range_problems(model, limit=10)} == {"E207"}


def test_importer_refuses_absurd_processing_times(tmp_path):
    out = tmp_path / "out.spd"
    proc, _ = _run(["-m", "spdl", "import", "jsp", str(CORPUS / "jsp_huge_time.txt"), "-o", str(out)], ROOT)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "E801" in proc.stderr and "far beyond any benchmark" in proc.stderr
    assert not out.exists()


# ---------------------------------------------------------------- made here


def test_a_megabyte_name(tmp_path):
    path = tmp_path / "long.spd"
    path.write_text("operation a;\nrobot r { can a = 1 s; }\njob " + "x" * 1_000_000 + " { plan { a } }\n")
    assert api(path)["codes"] == ["E005"]


def test_a_file_over_the_size_limit_is_not_read(tmp_path):
    path = tmp_path / "comments.spd"
    with path.open("w") as handle:
        line = "// " + "c" * 97 + "\n"
        for _ in range(200):
            handle.write(line * 1000)  # 20 MB, over the default 16 MiB
    assert cli(path) == ["E005"]
    assert api(path)["codes"] == ["E005"]


def test_the_size_limit_is_overridable(tmp_path):
    path = tmp_path / "small.spd"
    path.write_text("operation a;\nrobot r { can a = 1 s; }\njob j { plan { a } }\n" + "// padding\n" * 100)
    assert api(path)["codes"] == []
    assert api(path, env={"SPDL_MAX_SOURCE_BYTES": "200"})["codes"] == ["E005"]
    assert [d.code for d in spdl.check(path, max_bytes=200)] == ["E005"]
    # the includes share the budget
    (tmp_path / "main.spd").write_text('include "small.spd";\n')
    assert [d.code for d in spdl.check(tmp_path / "main.spd", max_bytes=600)] == ["E005"]


def test_many_comments_below_the_limit_are_fast(tmp_path):
    path = tmp_path / "comments.spd"
    path.write_text(("// " + "c" * 97 + "\n") * 50_000 + "operation a;\nrobot r { can a = 1 s; }\njob j { plan { a } }\n")
    assert api(path)["codes"] == []


def test_many_missing_semicolons_are_fast(tmp_path):
    path = tmp_path / "slips.spd"
    path.write_text("param a = 1\n" * 100_000)
    assert set(api(path)["codes"]) == {"E001"}


def test_a_thousand_file_include_chain(tmp_path):
    for i in range(1000):
        (tmp_path / f"f{i}.spd").write_text(f'include "f{i + 1}.spd";\n' if i < 999 else "operation a;\n")
    result = api(tmp_path / "f0.spd")
    assert "E205" in result["codes"] and "RecursionError" not in result["text"]


def test_deep_nesting_across_includes(tmp_path):
    body = "for i in 0..1 {\n" * 60 + "{inc}" + "}\n" * 60  # 60 per file (brackets: 64), 300 in all
    for i in range(5):
        (tmp_path / f"n{i}.spd").write_text(body.replace("{inc}", f'include "n{i + 1}.spd";\n' if i < 4 else ""))
    assert "E205" in api(tmp_path / "n0.spd")["codes"]


# issue 20: inputs that ran out of memory or took tens of seconds before a limit was counted before parsing
_HEAD = "operation a;\nrobot r { can a = 1 s; }\n"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_five_million_character_string(tmp_path):
    """Was a MemoryError: the string pattern kept ~330 bytes a character; now linear, refused by E206."""
    path = _write(tmp_path, "s.spd", _HEAD + 'param s = "' + "x" * 5_000_000 + '";\njob j { plan { a } }\n')
    assert api(path)["codes"] == ["E206"]


def test_a_ten_megabyte_block_comment_is_cheap(tmp_path):
    """Peaked at 1.6 GB; a closed comment is one token."""
    path = _write(tmp_path, "c.spd", _HEAD + "/*" + "x" * 10_000_000 + "*/\njob j { plan { a } }\n")
    assert api(path)["codes"] == []


@pytest.mark.parametrize("body", [";" * 16_000_000, "a " * 8_000_000], ids=["semicolons", "names"])
def test_millions_of_tokens_are_refused_before_parsing(tmp_path, body):
    """16 MB of `;` was a MemoryError (1 MB took 15 s); 8 million names took 8-12 s."""
    path = _write(tmp_path, "t.spd", _HEAD + body)
    assert cli(path) == ["E005"]
    result = api(path)
    assert result["codes"] == ["E005"] and "1,000,000 tokens" in result["text"]


def test_a_precedence_between_two_long_lists_is_counted_before_it_is_built(tmp_path):
    """`precedence xs -> xs` over 1,000 jobs made 1,000,000 arcs: 10 s and 935 MB."""
    jobs = "".join(f"job j{i} {{ plan {{ a }} }}\n" for i in range(1000))
    names = ", ".join(f"j{i}" for i in range(1000))
    path = _write(tmp_path, "p.spd", _HEAD + jobs + f"param xs = [{names}];\nprecedence xs -> xs;\n")
    result = api(path)
    assert result["codes"] == ["E205"] and "1,000,000 arcs" in result["text"]


def test_seventy_thousand_jobs_are_refused_before_parsing(tmp_path):
    """70,000 one-line jobs took 11-14 s and 510 MB (340,000 a MemoryError)."""
    path = _write(tmp_path, "j.spd", _HEAD + "".join(f"job j{i} {{ plan {{ a }} }}\n" for i in range(70_000)))
    result = api(path)
    assert result["codes"] == ["E005"] and "50,000" in result["text"]


def test_generated_declarations_count_against_the_same_limit(tmp_path):
    path = _write(tmp_path, "g.spd", _HEAD + "for i in 0..60000 { job j[i] { plan { a } } }\n")
    result = api(path)
    assert result["codes"] == ["E205"] and "50,000" in result["text"]


def test_a_long_operator_chain_is_refused_before_parsing(tmp_path):
    """`1+1+...+1` with 400,000 terms ran 11 s before E004."""
    path = _write(tmp_path, "sum.spd", "param x = " + "+".join(["1"] * 400_000) + ";\n")
    assert api(path)["codes"] == ["E004"]


def test_text_given_to_the_api_is_held_to_the_size_cap():
    """`spdl.check(text)` of 10 MB took 66 s and 2.27 GB; above the 16 MiB cap it is refused unread."""
    start = time.process_time()
    [d] = spdl.check("// x\n" * 4_000_000)
    assert d.code == "E005" and d.span is not None and time.process_time() - start < SECONDS
    [d] = spdl.check("a " * 2_000_000)
    assert d.code == "E005" and "tokens" in d.message


def test_a_hard_linked_include_counts_as_outside(tmp_path):
    """A hard link has no "real path" to check: its other names may be anywhere (a tarball can make one)."""
    project, outside = _project(tmp_path)
    os.link(outside / "secret.spd", project / "linked.spd")
    assert _codes('include "linked.spd";\n', project) == ["E503"]
    (project / "own.spd").write_text("operation a;\nrobot r { can a = 1 s; }\n")
    os.link(project / "own.spd", project / "own_too.spd")  # both names inside: still refused, and said why
    (project / "main.spd").write_text('include "own_too.spd";\n')
    [d] = spdl.check(project / "main.spd")
    assert d.code == "E503" and "hard links" in d.message


def test_special_files_on_the_command_line(tmp_path):
    fifo = tmp_path / "pipe.spd"
    os.mkfifo(fifo)
    for path in ("/dev/zero", "/dev/urandom", fifo, tmp_path):
        assert cli(path) == ["E504"], path
        assert api(path)["codes"] == ["E504"], path


# ---------------------------------------------------------------- include confinement


def _project(tmp_path: Path) -> tuple[Path, Path]:
    project, outside = tmp_path / "project", tmp_path / "outside"
    project.mkdir()
    outside.mkdir()
    (outside / "secret.spd").write_text("operation leaked;\nSECRET ROOT:x:0:0\n")
    (outside / "robots.spd").write_text("operation a;\nrobot r { can a = 1 s; }\n")
    return project, outside


def _codes(text: str, project: Path, **kw) -> list[str]:
    main = project / "main.spd"
    main.write_bytes(text.encode("utf-8"))
    diagnostics = spdl.check(main, **kw)
    shown = " ".join(str(d) + " ".join(d.notes) + (d.help or "") for d in diagnostics)
    assert "SECRET" not in shown and "root:x" not in shown.lower(), shown
    return [d.code for d in diagnostics]


def test_absolute_paths_are_refused(tmp_path):
    project, outside = _project(tmp_path)
    for target in ("/etc/passwd", "/proc/self/environ", "/dev/zero", str(outside / "secret.spd")):
        assert _codes(f'include "{target}";\n', project) == ["E503"], target


def test_dot_dot_escapes_are_refused(tmp_path):
    project, _ = _project(tmp_path)
    assert _codes('include "../outside/secret.spd";\n', project) == ["E503"]
    assert _codes('include "sub/../../outside/secret.spd";\n', project) == ["E503"]
    assert _codes('include "' + "../" * 40 + 'etc/passwd";\n', project) == ["E503"]


def test_symlinks_pointing_outside_are_refused(tmp_path):
    project, outside = _project(tmp_path)
    (project / "link.spd").symlink_to(outside / "secret.spd")
    (project / "passwd.spd").symlink_to("/etc/passwd")
    (project / "zero.spd").symlink_to("/dev/zero")
    (project / "dir").symlink_to(outside)
    for target in ("link.spd", "passwd.spd", "zero.spd", "dir/secret.spd"):
        assert _codes(f'include "{target}";\n', project) == ["E503"], target


def test_a_symlink_inside_the_project_is_fine(tmp_path):
    project, _ = _project(tmp_path)
    (project / "real.spd").write_text("operation a;\nrobot r { can a = 1 s; }\n")
    (project / "alias.spd").symlink_to(project / "real.spd")
    assert _codes('include "alias.spd";\njob j { plan { a } }\n', project) == []


def test_an_include_root_allows_a_folder_outside(tmp_path):
    project, outside = _project(tmp_path)
    text = 'include "../outside/robots.spd";\njob j { plan { a } }\n'
    assert _codes(text, project) == ["E503"]
    assert _codes(text, project, include_path=[outside]) == []
    assert spdl.load(project / "main.spd", include_path=[str(outside)]).jobs[0].name == "j"


def test_special_and_foreign_files_are_refused_even_inside_the_project(tmp_path):
    project, _ = _project(tmp_path)
    os.mkfifo(project / "pipe.spd")
    (project / "folder.spd").mkdir()
    (project / "notes.txt").write_text("SECRET token\n")
    (project / "notes.spd").symlink_to(project / "notes.txt")  # a .spd name for a file that is not one
    for target in ("pipe.spd", "folder.spd", "notes.txt", "notes.spd"):
        assert _codes(f'include "{target}";\n', project) == ["E504"], target


def test_a_nul_byte_in_an_include_path(tmp_path):
    project, _ = _project(tmp_path)
    assert _codes('include "a\x00b.spd";\n', project) == ["E504"]
    assert _codes('include "\x00";\n', project) == ["E504"]


def test_the_language_server_reader_is_confined_too(tmp_path):
    """A custom reader (the language server's open buffers) is only asked for paths inside the project."""
    project, outside = _project(tmp_path)
    asked: list[str] = []

    def read(path: str) -> str:
        asked.append(path)
        return Path(path).read_text(encoding="utf-8")

    text = f'include "{outside / "secret.spd"}";\ninclude "../outside/secret.spd";\ninclude "/etc/passwd";\n'
    result = spdl.compile_source(text, str(project / "main.spd"), read)
    assert [d.code for d in result.diagnostics] == ["E503"] * 3 and asked == []


# ---------------------------------------------------------------- properties

_PATH_PART = st.sampled_from(["..", ".", "/", "etc", "passwd", "a.spd", "x", "\x00", "~", "//", "dev", "zero", "proc"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(_PATH_PART, min_size=1, max_size=8).map("".join))
def test_no_include_path_reads_outside_or_raises(tmp_path, target):
    project = tmp_path / "p"
    project.mkdir(exist_ok=True)
    asked: list[str] = []

    def read(path: str) -> str:
        asked.append(path)
        raise FileNotFoundError(path)

    escaped = target.replace("\\", "\\\\").replace('"', '\\"')
    result = spdl.compile_source(f'include "{escaped}";\n', str(project / "main.spd"), read)
    real = os.path.realpath(project)
    assert all(os.path.realpath(p).startswith(real + os.sep) for p in asked), asked
    assert all(d.code in CODES for d in result.diagnostics)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(-5, 10**7), st.integers(-5, 10**7)), min_size=1, max_size=4),
       st.sampled_from(["", "point p[i] { at = (i, 0); }", "param x = i;"]))
# found by this test: 857,000 evaluations of loops over nothing were one unit each (68 s); a `for` now counts 8
@example(ranges=[(157, 302), (164, 6079), (225720, 0), (0, 0)], body="")
@example(ranges=[(0, 222_221), (3, 0)], body="")
def test_random_loop_nests_are_bounded(ranges, body):
    text = body
    for lo, hi in reversed(ranges):
        text = f"for i in {lo}..{hi} {{ {text} }}"
    # the work a nest asks for: a nest past the 2,000,000 limit is refused in seconds; one within it
    # is a (large) legitimate model, bounded per declaration it builds, not by a fixed number of seconds
    work = 1
    for lo, hi in ranges:
        work *= max(0, hi - lo)
    allowed = SECONDS if work > 2_000_000 or not body else SECONDS + 1e-4 * work
    spdl.check("")  # the parser is built once per process: not this input's time
    start = time.process_time()
    diagnostics = spdl.check(text)
    assert time.process_time() - start < allowed
    assert all(d.code in CODES for d in diagnostics)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.sampled_from(["a + a", "[a, a]", "a + [1]", "[a]", "a"]), min_size=1, max_size=40))
def test_random_value_growth_is_bounded(steps):
    chain = ["param v0 = [1, 2, 3];"] + [f"param v{i + 1} = {s.replace('a', f'v{i}')};" for i, s in enumerate(steps)]
    spdl.check("")
    start = time.process_time()
    diagnostics = spdl.check("\n".join(chain))
    assert time.process_time() - start < SECONDS
    assert all(d.code in CODES for d in diagnostics)


# ---------------------------------------------------------------- the commands' bad values (issue 20)
EXAMPLE = ROOT / "examples" / "block_and_post.spd"
_HUGE = "1" * 5000
#: (case, command after `python -m spdl`, files to write {name: text}, exit code, words the message must hold)
COMMANDS = [
    ("seed above 2^31-1", ["solve", EXAMPLE, "--seed", "2147483648"], {}, 2, "--seed: the seed must be from 0"),
    ("negative seed, random", ["solve", EXAMPLE, "--method", "random", "--seed", "-1"], {}, 2, "--seed"),
    ("negative seed, simulate", ["simulate", EXAMPLE, "--seed", "-1"], {}, 2, "--seed"),
    ("negative seed, execute", ["execute", EXAMPLE, "-p", "ect", "--seed", "-1"], {}, 2, "--seed"),
    ("snapshot time 1e16", ["solve", EXAMPLE, "--method", "ect", "--state", "s.json"], {"s.json": '{"time": 1e16}'},
     1, "time: 1e16 is too large"),
    ("robot at 1e20", ["solve", EXAMPLE, "--state", "s.json"], {"s.json": '{"robots": {"gripper": {"at": [1e20, 0]}}}'},
     1, "robots.gripper.at[0]: 1e20"),
    ("until 1e300", ["mdp", EXAMPLE, "--state", "s.json"],
     {"s.json": '{"in_progress": [{"job": "move_block", "robots": ["gripper"], "until": 1e300}]}'}, 1,
     "in_progress[0].until: 1e300"),
    ("5,000 digits in --state", ["solve", EXAMPLE, "--method", "greedy", "--state", "s.json"],
     {"s.json": '{"time": ' + _HUGE + "}"}, 1, "time: 1111"),
    ("5,000 digits to verify", ["verify", EXAMPLE, "s.json"],
     {"s.json": '{"status": "x", "makespan": ' + _HUGE + ', "jobs": []}'}, 1, "makespan: 1111"),
    ("a trillion episodes, simulate", ["simulate", EXAMPLE, "-n", "1000000000000"], {}, 2, "-n/--episodes: at most"),
    ("a trillion episodes, execute", ["execute", EXAMPLE, "-n", "1000000000000", "-p", "ect"], {}, 2,
     "-n/--episodes: at most 1,000,000 episodes"),
    ("a million workers", ["execute", EXAMPLE, "-j", "1000000", "-p", "ect"], {}, 2, "-j/--workers: at most 256"),
    ("a billion design points", ["sweep", EXAMPLE, "-D", "N=1..1000000000"], {}, 2, "the range `1..1000000000`"),
    ("--ray auto without a cluster", ["execute", EXAMPLE, "-n", "2", "-p", "ect", "--ray", "auto"], {}, 1, "Ray"),
    ("a missing input", ["check", "nosuch.spd"], {}, 1, "error[E505]: input file not found: nosuch.spd"),
]


@pytest.mark.parametrize("case, argv, files, code, words", COMMANDS, ids=[c[0] for c in COMMANDS])
def test_bad_values_given_to_the_commands(tmp_path, case, argv, files, code, words):
    """Each is refused with its place (the flag, the JSON path, the file) and exit 1 or 2, never 3, in seconds
    under 1 GiB; the seconds include starting Python and importing the solver, which the front end's cases do not."""
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    proc, seconds = _run(["-m", "spdl", *map(str, argv)], tmp_path)
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr[-2000:]
    assert words in proc.stderr, proc.stderr[-2000:]
    assert seconds < SECONDS + 5, seconds  # wall time with start-up: 1.2-1.7 s each on the shared 2-core machine
