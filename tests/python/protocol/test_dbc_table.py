"""The frame tables in README.md and docs/protocol.md are generated from the DBC, never typed by hand."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest


def _tool(repo_dir: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location("dbc_table", repo_dir / "protocol" / "tools" / "dbc_table.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _check(repo_dir: Path, doc: Path) -> None:
    tool = _tool(repo_dir)
    current = tool.region(doc.read_text(encoding="utf-8"))
    if current is None:
        pytest.skip(f"{doc.name} has no {tool.BEGIN} ... {tool.END} markers yet")
    expected = tool.table(tool.load(tool.DEFAULT_DBC))
    assert current == expected, (
        f"the frame table in {doc} is stale: run .venv/bin/python protocol/tools/dbc_table.py --update {doc}"
    )


def test_readme_table_is_generated(repo_dir: Path) -> None:
    _check(repo_dir, repo_dir / "README.md")


def test_protocol_doc_table_is_generated(repo_dir: Path) -> None:
    _check(repo_dir, repo_dir / "docs" / "protocol.md")


def test_update_rewrites_only_the_region(repo_dir: Path, tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text("before\n<!-- frame-table:begin -->\nold\n<!-- frame-table:end -->\nafter\n", encoding="utf-8")
    script = repo_dir / "protocol" / "tools" / "dbc_table.py"
    subprocess.run([sys.executable, str(script), "--update", str(doc)], check=True, capture_output=True)
    text = doc.read_text(encoding="utf-8")
    assert text.startswith("before\n<!-- frame-table:begin -->\n| ID | Frame |")
    assert text.endswith("<!-- frame-table:end -->\nafter\n")
    assert "old" not in text
    printed = subprocess.run([sys.executable, str(script)], check=True, capture_output=True, text=True).stdout
    assert printed in text


def test_update_without_markers_fails(repo_dir: Path, tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text("no markers\n", encoding="utf-8")
    script = repo_dir / "protocol" / "tools" / "dbc_table.py"
    res = subprocess.run([sys.executable, str(script), "--update", str(doc)], capture_output=True, text=True)
    assert res.returncode == 1
    assert "frame-table:begin" in res.stderr
