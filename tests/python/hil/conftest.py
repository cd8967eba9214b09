"""Fixtures of the hil tests: a build tree whose tank-plant and tank-controller are the stand-ins of fakes/."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
FAKE = Path(__file__).resolve().parent / "fakes" / "fake_node.py"


@pytest.fixture()
def fake_build(tmp_path: Path) -> Path:
    bin_dir = tmp_path / "build" / "bin"
    bin_dir.mkdir(parents=True)
    for name, role in (("tank-plant", "plant"), ("tank-controller", "controller")):
        exe = bin_dir / name
        exe.write_text(f'#!/bin/sh\nexec {sys.executable} {FAKE} {role} "$@"\n')
        exe.chmod(0o755)
    return tmp_path / "build"
