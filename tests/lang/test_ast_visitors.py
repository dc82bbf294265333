"""Every stage that treats node kinds differently is a visitor, and each handles its whole family:
a new kind of node that a stage forgets is a failing test here, not a silent gap."""

from __future__ import annotations

import pytest

from spdl.lang import ast
from spdl.lang.expand import Expander
from spdl.lang.format import _Text
from spdl.lsp.index import Index


@pytest.mark.parametrize("visitor", [Expander, _Text, Index], ids=lambda v: v.__name__)
def test_each_visitor_handles_its_family(visitor):
    assert visitor.handles and visitor.unhandled() == []


def test_the_families_are_the_unions():
    assert set(ast.EXPRESSIONS) == set(ast.Expr.__args__)
    assert set(ast.ITEMS) == set(ast.Item.__args__)
    assert set(ast.STATEMENTS) == set(ast.Stmt.__args__)


def test_an_unhandled_node_is_said_by_name():
    class Partial(ast.Visitor[str]):
        handles = ast.EXPRESSIONS

        def visit_Number(self, node: ast.Number) -> str:
            return node.text

    assert "String" in Partial.unhandled()
    with pytest.raises(TypeError, match="Partial does not handle a String node"):
        Partial().visit(ast.String("x", None))
