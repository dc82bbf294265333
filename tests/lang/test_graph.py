"""The precedence DAG as DOT, checked structurally (Graphviz need not be installed)."""

from __future__ import annotations

import re

import spdl
from spdl import ir
from spdl.lang.graph import quote, to_dot

ID = r'"(?:[^"\\]|\\.)*"'
NODE = re.compile(rf"^    ({ID}) \[label=({ID})\];$")
EDGE = re.compile(rf"^    ({ID}) -> ({ID})(?: \[(.*)\])?;$")
ATTR = re.compile(r'^    (rankdir=LR|node \[.*\]|edge \[.*\]);$')


def unquote(text: str) -> str:
    assert text[0] == text[-1] == '"'
    return re.sub(r"\\(.)", lambda m: "\n" if m.group(1) == "n" else m.group(1), text[1:-1])


def parse(dot: str):
    """Nodes (id → label lines) and edges (source, target, attributes) of our DOT output."""
    lines = dot.splitlines()
    assert re.fullmatch(rf"digraph {ID} \{{", lines[0]), lines[0]
    assert lines[-1] == "}"
    assert dot.endswith("}\n")
    nodes, edges = {}, []
    for line in lines[1:-1]:
        if m := NODE.match(line):
            nodes[unquote(m.group(1))] = unquote(m.group(2)).split("\n")
        elif m := EDGE.match(line):
            edges.append((unquote(m.group(1)), unquote(m.group(2)), m.group(3) or ""))
        else:
            assert ATTR.match(line), f"unexpected DOT line: {line!r}"
    return nodes, edges


def test_block_and_post(root):
    model = spdl.load(root / "examples/block_and_post.spd")
    nodes, edges = parse(to_dot(model))
    assert list(nodes) == ["move_block", "move_post", "weld_post"]
    assert nodes["move_block"] == ["move_block", "(move block)", "grasp"]
    assert nodes["weld_post"] == ["weld_post", "(affix seam)", "grasp, weld"]
    assert [(a, b) for a, b, _ in edges] == [
        ("move_block", "move_post"), ("move_post", "weld_post"), ("move_block", "weld_post")]
    attrs = {(a, b): attr for a, b, attr in edges}
    assert attrs[("move_block", "move_post")] == ""
    continuity = attrs[("move_post", "weld_post")]
    assert "style=bold" in continuity and "color=blue" in continuity and 'label="grasp"' in continuity


GENERATED = """
operation grasp, weld;
robot a { can grasp = 1 s; can weld = 1 s; }
robot b { can grasp = 1 s; can weld = 1 s; }
for i in 1..=3 { job strut[i] { plan { grasp } } }
job node { plan main { grasp, weld by a } plan alt { weld } }
job q["x\\"y"] { plan { grasp } }
precedence strut[1] -> strut[2] -> strut[3] -> node;
precedence strut[1] -> strut[2];
continuity strut[2] -> strut[3] on grasp;
precedence node -> q["x\\"y"];
"""


def test_generated_names_are_quoted_and_arcs_drawn_once():
    model = spdl.loads(GENERATED, "g.spd")
    dot = to_dot(model)
    nodes, edges = parse(dot)
    assert list(nodes) == ["strut[1]", "strut[2]", "strut[3]", "node", 'q[x"y]']
    assert '"strut[3]"' in dot and r'"q[x\"y]"' in dot
    assert nodes["node"] == ["node", "(task)", "main: grasp, weld by a", "alt: weld"]
    pairs = [(a, b) for a, b, _ in edges]
    assert pairs == [("strut[1]", "strut[2]"), ("strut[2]", "strut[3]"), ("strut[3]", "node"), ("node", 'q[x"y]')]
    assert len(pairs) == len(set(pairs))  # the repeated arc and the continuity arc appear once
    marked = [(a, b) for a, b, attr in edges if "color=blue" in attr]
    assert marked == [("strut[2]", "strut[3]")]


def test_output_is_stable():
    assert to_dot(spdl.loads(GENERATED, "g.spd")) == to_dot(spdl.loads(GENERATED, "other.spd"))


def test_several_operations_on_one_continuity_arc_and_a_dangling_one():
    plan = [ir.Plan(name="p1", operations=[ir.PlanOperation(operation="grasp"), ir.PlanOperation(operation="weld")])]
    model = ir.Model(
        jobs=[ir.Job(name=n, plans=plan) for n in ("a", "b", "c")],
        precedence=[ir.Arc(source="a", target="b")],
        continuity=[ir.Continuity(source="a", target="b", operation="grasp"),
                    ir.Continuity(source="a", target="b", operation="weld"),
                    ir.Continuity(source="b", target="c", operation="grasp")],
    )
    dot = to_dot(model)
    assert dot.startswith('digraph "precedence" {')
    _, edges = parse(dot)
    attrs = {(a, b): attr for a, b, attr in edges}
    assert 'label="grasp, weld"' in attrs[("a", "b")]
    assert "dashed" in attrs[("b", "c")] and "color=red" in attrs[("b", "c")]


def test_empty_model():
    nodes, edges = parse(to_dot(ir.Model(name="empty")))
    assert nodes == {} and edges == []


def test_quote():
    assert quote("node") == '"node"'
    assert quote('a"b') == r'"a\"b"'
    assert quote("a\\b") == r'"a\\b"'
    assert quote("two\nlines") == r'"two\nlines"'
