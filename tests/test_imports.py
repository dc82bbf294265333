"""The package's import graph (static, with ``ast``, as ../shared/tools/import_cycles.py builds it):
no cycles, and no module below the faces imports the command line."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "spdl"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        mods[name] = path
    return mods


def _targets(node: ast.AST, package: str) -> list[str]:
    """The modules an import statement names, or those a lazy registration names as ``"module:attr"``."""
    if isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            parts = package.split(".")[: len(package.split(".")) - node.level + 1]
            base = ".".join(parts + ([node.module] if node.module else []))
        return [base] + [f"{base}.{a.name}" for a in node.names]
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) in REGISTRATIONS:
        return [arg.value.partition(":")[0] for arg in node.args
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and ":" in arg.value]
    return []


#: calls that register a backend, rule or policy by ``"module:attr"``, imported when first looked up
REGISTRATIONS = {"register_lazy", "register_rule", "register_policy"}


def _graph() -> dict[str, set[str]]:
    """Module → the package's modules it imports anywhere: inside functions (lazy imports), by lazy
    registration, and the packages an import runs first (``import a.b.c`` runs ``a/b/__init__``), except the
    importing module's own packages, which are already running."""
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        is_init = path.name == "__init__.py"
        package = name if is_init else name.rsplit(".", 1)[0]
        own = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 2)}
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            for target in _targets(node, package):
                parts = target.split(".")
                for depth in range(1, len(parts) + 1):
                    module = ".".join(parts[:depth])
                    if module in mods and module not in own:
                        edges[name].add(module)
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    found: list[list[str]] = []

    def visit(u: str, stack: list[str]) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(edges[u]):
            if state.get(v) == 1:
                found.append(stack[stack.index(v):] + [v])
            elif not state.get(v):
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for m in sorted(edges):
        if not state.get(m):
            visit(m, [])
    return found


def test_the_import_graph_is_acyclic():
    # lazy imports, lazy registrations and the packages an import runs first all count: none closes a cycle
    cycles = _cycles(_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_graph_sees_imports_inside_functions_registrations_and_packages():
    edges = _graph()
    assert "spdl.cli.common" in edges["spdl.cli.solve"]
    assert "spdl.scheduling.verify" in edges["spdl.api"]  # a lazy import, inside verify()
    assert "spdl.backends.gym_target" in edges["spdl.backends"]  # a lazy registration
    assert "spdl.backends" in edges["spdl.cli.common"]  # `from spdl.backends.base import ...` runs the package first
    assert "spdl" not in edges["spdl.api"]  # its own package is already running


#: imported before the fork, so each child pays only for the package's own modules: third-party libraries
#: cannot make an import cycle of spdl's, and with them loaded once the test takes seconds, not minutes
THIRD_PARTY = ("numpy", "scipy.sparse", "pydantic", "networkx", "lark", "rich.console", "gymnasium", "matplotlib",
               "ortools.sat.python.cp_model", "pygls.server", "lsprotocol.types", "hypothesis")

FORKED_IMPORTS = """
import importlib, os, sys, traceback
for name in {third_party!r}:
    try:
        importlib.import_module(name)
    except ImportError:
        pass
assert not any(m == "spdl" or m.startswith("spdl.") for m in sys.modules)
failed, running = [], {{}}


def reap():
    pid, status = os.wait()
    if status:
        failed.append(running[pid])
    del running[pid]


for module in {modules!r}:
    if len(running) >= 2:
        reap()
    pid = os.fork()
    if pid == 0:
        try:
            importlib.import_module(module)
        except BaseException:
            sys.stderr.write(module + ":\\n" + traceback.format_exc())
            os._exit(1)
        os._exit(0)
    running[pid] = module
while running:
    reap()
failed.sort()
print("failed:", failed)
sys.exit(1 if failed else 0)
"""


def test_every_module_imports_on_its_own():
    """``import spdl.X`` first, in an interpreter where no module of spdl ran yet (a fork of one that only
    imported the third-party libraries): an import cycle shows as a partially initialised module."""
    modules = sorted(_modules())
    script = FORKED_IMPORTS.format(third_party=THIRD_PARTY, modules=modules)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr[-4000:]
    assert done.stdout.strip() == "failed: []" and len(modules) > 80


def test_a_module_that_fails_on_its_own_is_seen(tmp_path: Path):
    # the check above must be able to fail: a two-module cycle through ``from ... import name``
    (tmp_path / "cyc").mkdir()
    (tmp_path / "cyc" / "__init__.py").write_text("from cyc.a import A\n")
    (tmp_path / "cyc" / "a.py").write_text("from cyc.b import B\nA = 1\n")
    (tmp_path / "cyc" / "b.py").write_text("from cyc import A\nB = 2\n")
    script = FORKED_IMPORTS.format(third_party=(), modules=["cyc.b"])
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 1 and "failed: ['cyc.b']" in done.stdout and "partially initialized" in done.stderr


def test_nothing_below_the_faces_imports_the_cli():
    faces = ("spdl.cli", "spdl.lsp", "spdl.__main__")  # python -m spdl is the command line too
    offenders = sorted(
        f"{m} imports {t}"
        for m, targets in _graph().items() if not m.startswith(("spdl.cli", "spdl.__main__"))
        for t in targets if t == "spdl.cli" or t.startswith("spdl.cli.")
    )
    assert not offenders, offenders
    below = [m for m in _graph() if not m.startswith(faces)]
    assert "spdl.api" in below and "spdl.gym.simulate" in below


def test_the_old_cli_modules_are_gone():
    assert not (PACKAGE / "cli.py").exists() and not (PACKAGE / "mdp" / "cli.py").exists()
    assert (PACKAGE / "cli" / "__init__.py").exists()
