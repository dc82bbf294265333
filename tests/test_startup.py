"""A fast start (bench/startup.py, docs/benchmarks.md "Start-up"): what `spdl check` does not import, the
parser built for one command group, the cached Lark parser, and the light graph code that replaced networkx on
the front end's path, each checked to answer as before."""

from __future__ import annotations

import argparse
import importlib
import os
import random
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

from spdl import api, ir
from spdl import cli as spdl_cli
from spdl.lang import parser
from spdl.structure import Precedence, _matching_size

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "block_and_post.spd"
BAD = sorted((ROOT / "examples" / "bad").glob("*.spd"))

#: what the command line's check must never load (each costs a tenth of a second or more)
HEAVY = ("networkx", "numpy", "scipy", "ortools", "gymnasium", "matplotlib", "spdl.backends", "spdl.cpsat",
         "spdl.gym", "spdl.mdp.build")


def _fresh(code: str, tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT,
                          env={**os.environ, "SPDL_CACHE_DIR": str(tmp_path / "cache"), **env})


def test_check_imports_no_heavy_library(tmp_path: Path):
    roots = [h for h in HEAVY if "." not in h]
    code = (f"import sys; from spdl.cli import main; code = main(['check', {str(EXAMPLE)!r}]); "
            f"print(code, sorted(m for m in sys.modules if m.split('.')[0] in {roots!r} or m in {list(HEAVY)!r}))")
    done = _fresh(code, tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split(None, 1) == ["0", "[]\n"], done.stdout


def test_version_imports_no_command_module(tmp_path: Path):
    groups = tuple(f"spdl.cli.{group}" for group in spdl_cli.GROUPS)
    code = ("import sys; from spdl.cli import main; main(['--version']); "
            f"print(sorted(m for m in sys.modules if m.startswith({groups + ('spdl.ir', 'spdl.lang.parser', 'pydantic', 'lark')!r})))")
    done = _fresh(code, tmp_path)
    assert done.stdout.splitlines() == ["spdl 0.1.0", "[]"], done.stdout + done.stderr


def _commands_by_group() -> dict[str, str]:
    """Every command each group adds (its ``add_commands`` run with a recorder)."""
    found: dict[str, str] = {}
    for group in spdl_cli.GROUPS:
        def record(name, func, help, description, *, model=True, _group=group):
            found[name] = _group
            return argparse.ArgumentParser(add_help=False)

        importlib.import_module(f"spdl.cli.{group}").add_commands(record)
    return found


def test_the_command_table_is_what_the_groups_add():
    assert _commands_by_group() == spdl_cli.COMMAND_GROUPS


def _subcommands(built: argparse.ArgumentParser) -> set[str]:
    action = next(a for a in built._actions if isinstance(a, argparse._SubParsersAction))
    return set(action.choices)


def test_a_named_command_builds_only_its_group():
    assert _subcommands(spdl_cli.build_parser("check")) == {"check", "fmt", "schema", "graph"}
    assert _subcommands(spdl_cli.build_parser()) == set(spdl_cli.COMMAND_GROUPS)


def test_a_command_the_table_misses_or_misplaces_is_still_found(monkeypatch):
    monkeypatch.setitem(spdl_cli.COMMAND_GROUPS, "verify", "check")  # wrong group
    assert "verify" in _subcommands(spdl_cli.build_parser("verify"))
    monkeypatch.delitem(spdl_cli.COMMAND_GROUPS, "verify")  # missing
    assert spdl_cli._command_named(["verify", "m.spd", "s.json"]) is None


@pytest.mark.parametrize(("argv", "command"), [
    (["check", "m.spd"], "check"),
    (["--color", "never", "check", "m.spd"], "check"),
    (["--color=always", "solve", "m.spd"], "solve"),
    (["--help"], None),
    (["chek", "m.spd"], None),
    ([], None),
])
def test_the_command_is_read_before_the_parser_is_built(argv, command):
    assert spdl_cli._command_named(argv) == command


def test_usage_errors_read_as_with_the_whole_parser(capsys):
    assert spdl_cli.main(["check", "--time-limt", "3", str(EXAMPLE)]) == 2
    assert "unknown option `--time-limt`" in capsys.readouterr().err
    assert spdl_cli.main(["chek", str(EXAMPLE)]) == 2
    assert "unknown command `chek`; did you mean `check`?" in capsys.readouterr().err


def test_the_collector_is_paused_only_through_language_commands(monkeypatch):
    import gc

    import spdl.cli.check
    import spdl.cli.solve

    seen: list[tuple[str, bool]] = []
    monkeypatch.setattr(spdl.cli.check, "cmd_check", lambda args: seen.append(("check", gc.isenabled())) or 0)
    monkeypatch.setattr(spdl.cli.solve, "cmd_verify", lambda args: seen.append(("verify", gc.isenabled())) or 0)
    assert spdl_cli.main(["check", str(EXAMPLE)]) == 0 and gc.isenabled()
    assert spdl_cli.main(["verify", str(EXAMPLE), "s.json"]) == 0 and gc.isenabled()
    assert seen == [("check", False), ("verify", True)]


# ------------------------------------------------------------------ the cached parser
@pytest.fixture
def cache(tmp_path: Path, monkeypatch):
    """A cache folder of the test's own, and a fresh parser (the cached one is cleared after too)."""
    folder = tmp_path / "cache"
    monkeypatch.setenv(parser.CACHE_VARIABLE, str(folder))
    parser._lark.cache_clear()
    yield folder
    parser._lark.cache_clear()


class _Counting(parser.Lark):
    builds = 0

    def __init__(self, *args, **kwargs):
        type(self).builds += 1
        super().__init__(*args, **kwargs)


@pytest.fixture
def counting(monkeypatch):
    _Counting.builds = 0
    monkeypatch.setattr(parser, "Lark", _Counting)
    return _Counting


def test_the_parser_is_built_once_then_loaded(cache: Path, counting):
    parser._lark()
    files = list(cache.iterdir())
    assert counting.builds == 1 and len(files) == 1 and files[0].name.startswith("parser-")
    if os.name == "posix":
        assert files[0].stat().st_mode & 0o777 == 0o600 and cache.stat().st_mode & 0o777 == 0o700
    parser._lark.cache_clear()
    parser._lark()
    assert counting.builds == 1  # loaded, not built


@pytest.mark.parametrize("damage", ["truncated", "garbage", "writable by others", "a folder"])
def test_a_bad_cache_file_is_never_used(cache: Path, counting, damage: str):
    parser._lark()
    (path,) = cache.iterdir()
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:1000])
    elif damage == "garbage":
        path.write_bytes(b"not a pickle")
    elif damage == "writable by others":
        if os.name != "posix":
            pytest.skip("POSIX modes")
        path.chmod(0o666)
    else:
        path.unlink()
        path.mkdir()
    parser._lark.cache_clear()
    assert api.check("model m { unit time = s; }\n") == []
    assert counting.builds == 2


def test_no_cache_folder_or_an_unwritable_one_still_parses(tmp_path: Path, monkeypatch, counting):
    monkeypatch.setenv(parser.CACHE_VARIABLE, "")
    parser._lark.cache_clear()
    assert parser._cache_path("x") is None and api.check("model m { unit time = s; }\n") == []
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(parser.CACHE_VARIABLE, str(blocker / "cache"))  # below a file: cannot be made
    parser._lark.cache_clear()
    assert api.check("model m { unit time = s; }\n") == []
    assert counting.builds == 2
    parser._lark.cache_clear()


def test_the_cache_key_follows_the_grammar(cache: Path):
    assert parser._cache_path("a") != parser._cache_path("b")
    assert parser._cache_path("a") == parser._cache_path("a")


def _all_diagnostics() -> list[list[str]]:
    return [[str(d) for d in api.check(path)] for path in BAD + [EXAMPLE]]


def test_a_loaded_parser_reports_what_a_built_one_does(cache: Path, counting):
    built = _all_diagnostics()
    parser._lark.cache_clear()
    loaded = _all_diagnostics()
    assert counting.builds == 1 and built == loaded and any(built)


# ------------------------------------------------------------------ the graph code without networkx
def test_the_matching_size_is_networkx_hopcroft_karp():
    rng = random.Random(7)
    for _ in range(3000):
        robots = rng.randint(1, 6)
        candidates = [tuple(f"r{j}" for j in range(robots) if rng.random() < 0.4) for _ in range(rng.randint(1, 6))]
        expected = -1
        if all(candidates):
            graph = nx.Graph()
            ops = [("op", i) for i in range(len(candidates))]
            graph.add_nodes_from(ops)
            graph.add_edges_from((("op", i), ("robot", r)) for i, c in enumerate(candidates) for r in c)
            expected = sum(1 for n in nx.bipartite.hopcroft_karp_matching(graph, top_nodes=ops) if n[0] == "op")
        assert _matching_size(candidates) == expected, candidates


def test_a_long_plan_is_matched_without_recursion():
    chain = [(f"r{i}", f"r{i + 1}") for i in range(5000)]  # each augmenting path runs the whole chain
    assert _matching_size(list(reversed(chain))) == 5000


def test_the_precedence_graph_answers_as_networkx():
    rng = random.Random(11)
    for _ in range(500):
        nodes = [f"j{i}" for i in range(rng.randint(1, 8))]
        arcs = [(rng.choice(nodes), rng.choice(nodes)) for _ in range(rng.randint(0, 10))]
        arcs += [(rng.choice(nodes), "ghost")] if rng.random() < 0.1 else []
        light = Precedence(nodes, arcs)
        graph = nx.DiGraph()
        graph.add_nodes_from(nodes)
        graph.add_edges_from(arcs)
        order = light.topological_order()
        assert (order is not None) == nx.is_directed_acyclic_graph(graph)
        if order is not None:
            assert sorted(order) == sorted(graph) and all(order.index(u) < order.index(v) for u, v in graph.edges)
        for u in graph:
            assert light.predecessors(u) == list(graph.predecessors(u))
            assert light.successors(u) == list(graph.successors(u))
            for v in graph:
                assert light.has_edge(u, v) == graph.has_edge(u, v)
                assert light.reaches(u, v) == nx.has_path(graph, u, v)


def test_a_cycle_is_still_worded_by_networkx():
    model = api.loads("""model m { unit time = s; unit distance = m; tick = 1 s; }
operation op;
robot r { at = (0, 0); speed = 1 m/s; can op = 1 s; }
job a { plan { op } }
job b { plan { op } }
job c { plan { op } }
precedence a -> b;
precedence b -> c;
""")
    cyclic = model.model_copy(update={"precedence": [*model.precedence, ir.Arc(source="c", target="a")]})
    (cycle,) = [d for d in api.validate(cyclic) if d.code == "E401"]
    assert cycle.message == "precedence cycle: a -> b -> c -> a"
