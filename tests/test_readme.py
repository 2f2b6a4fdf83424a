"""The README's library example runs, and uses only the public API."""

from __future__ import annotations

import ast
import re

import pytest
from conftest import ROOT

import cpsdesign

README = ROOT / "README.md"


def python_blocks(text: str) -> list[str]:
    """The contents of the ```python fenced blocks of a Markdown text, in order."""
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_python_blocks_extracts_fenced_code_only():
    text = "intro\n```python\nx = 1\n```\n```sh\nls\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == ["x = 1\n", "y = 2\n"]


def _example() -> str:
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert blocks, "README.md has no ```python block"
    return "\n".join(blocks)


def test_example_uses_only_public_names():
    tree = ast.parse(_example())
    used = {node.attr for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "cd"}
    assert used and used <= set(cpsdesign.__all__), sorted(used - set(cpsdesign.__all__))
    private = [node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute) and node.attr.startswith("_")]
    assert private == []
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert not any(isinstance(n, ast.ImportFrom) and (n.module or "").startswith("cpsdesign.") for n in imports)


def test_readme_example_runs(monkeypatch, capsys):
    # The README states its paths relative to a checkout; its assertions check the norms
    # against python-control and the bundle round trip against the golden bundle.
    monkeypatch.chdir(ROOT)
    exec(compile(_example(), str(README), "exec"), {"__name__": "__readme__"})
    lines = capsys.readouterr().out.splitlines()
    # The paper's nominal levels (case study): gamma_theta_a = 0.4000, gamma_r_y = 6.2406.
    g_theta, g_ry = map(float, lines[0].split())
    assert g_theta == pytest.approx(0.4, rel=1e-9) and g_ry == pytest.approx(6.2406, abs=5e-5)
    assert lines[-1].startswith("True ")
