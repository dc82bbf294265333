"""The package's import graph (static, with ``ast``, as ../shared/tools/import_cycles.py builds it):
no cycles, and no module below the faces imports the command line."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "spdl"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        mods[name] = path
    return mods


def _graph() -> dict[str, set[str]]:
    """Module → the package's modules it imports anywhere (functions included); an ``__init__``
    importing its own submodules is not counted (a package registering its parts)."""
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        is_init = path.name == "__init__.py"
        package = name if is_init else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([node.module] if node.module else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for target in targets:
                if target in mods and target != name and not (is_init and target.startswith(name + ".")):
                    edges[name].add(target)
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
    cycles = _cycles(_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_graph_sees_imports_inside_functions():
    edges = _graph()
    assert "spdl.cli.common" in edges["spdl.cli.solve"]
    assert "spdl.scheduling.verify" in edges["spdl.api"]  # a lazy import, inside verify()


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
