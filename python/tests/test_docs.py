"""docs/python.md runs: its `python` blocks, in order, in one namespace (```py blocks are shown,
not run: they need a real cluster)."""

from __future__ import annotations

import os
import re

from conftest import ROOT


def test_the_guide_runs(tmp_path, capsys):
    text = (ROOT / "docs" / "python.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) >= 5, "the guide lost its examples"
    namespace: dict = {}
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for i, code in enumerate(blocks):
            exec(compile(code, f"docs/python.md block {i + 1}", "exec"), namespace)
    finally:
        os.chdir(cwd)
    png = (tmp_path / "clone.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert "k must be at least 1" in capsys.readouterr().out
