"""The language server reads includes as `spdl check` does: confined, guarded, within the workspace."""

from __future__ import annotations

import os
from pathlib import Path

from spdl.lsp.project import Project, path_to_uri


def _codes(project: Project, path: str) -> list[str]:
    uri = path_to_uri(path)
    project.open(uri, Path(path).read_text(encoding="utf-8"), 1)
    return [d.code for d in project.analysis(path).compilation.diagnostics]


def test_workspace_folders_are_include_roots(tmp_path):
    (tmp_path / "shared").mkdir()
    (tmp_path / "proj").mkdir()
    (tmp_path / "shared" / "ops.spd").write_text("operation w;\n")
    model = tmp_path / "proj" / "m.spd"
    model.write_text('include "../shared/ops.spd";\nrobot r { can w = 1 s; }\njob j { plan { w } }\n')
    assert "E503" in _codes(Project(), str(model))
    assert _codes(Project(include_path=[str(tmp_path)]), str(model)) == []


def test_an_include_of_a_device_is_refused_without_reading_it(tmp_path):
    model = tmp_path / "m.spd"
    model.write_text('include "/dev/zero";\n')
    codes = _codes(Project(include_path=[os.sep]), str(model))
    assert codes and codes[0] in ("E503", "E504")
