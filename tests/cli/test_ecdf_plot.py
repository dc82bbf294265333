"""`spdl execute --plot`: policies whose makespans coincide are said to, not hidden under one line."""

from __future__ import annotations

import pytest

from spdl.cli.execute import plot_ecdf


@pytest.fixture
def figures(monkeypatch):
    """The figures plot_ecdf draws (it closes them once saved)."""
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    made = []
    subplots = plt.subplots

    def recording(*args, **kwargs):
        fig, ax = subplots(*args, **kwargs)
        made.append(fig)
        return fig, ax

    monkeypatch.setattr(plt, "subplots", recording)
    return made


def test_coinciding_policies_share_a_line_named_for_all(figures, tmp_path):
    same = [43.0, 41.0, 44.0, 43.0]
    plot_ecdf(str(tmp_path / "e.png"), {"replay": same, "replan": list(same), "ect": same, "random": [60.0, 80.0]},
              "t", "s")
    (fig,) = figures
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["replay = replan = ect (mean 42.8, the same makespans)", "random (mean 70.0)"]
    assert len(ax.get_lines()) == 2
    assert ax.get_lines()[0].get_linestyle() != ax.get_lines()[1].get_linestyle()
    assert (tmp_path / "e.png").stat().st_size > 1000


def test_different_policies_keep_their_own_lines(figures, tmp_path):
    plot_ecdf(str(tmp_path / "e.svg"), {"replay": [1.0, 2.0], "replan": [1.0, 2.5], "ect": []}, "t", "s")
    labels = [t.get_text() for t in figures[0].axes[0].get_legend().get_texts()]
    assert labels == ["replay (mean 1.5)", "replan (mean 1.8)"]
