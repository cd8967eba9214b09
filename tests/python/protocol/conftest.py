"""Fixtures of the protocol tests: the DBC loaded with cantools and the built tank-bus tool."""

from __future__ import annotations

from pathlib import Path

import cantools
import pytest
from cantools.database.can import Database


@pytest.fixture(scope="session")
def dbc_path(repo_dir: Path) -> Path:
    return repo_dir / "protocol" / "tank_rig.dbc"


@pytest.fixture(scope="session")
def db(dbc_path: Path) -> Database:
    loaded = cantools.database.load_file(str(dbc_path), strict=True)
    assert isinstance(loaded, Database)
    return loaded


@pytest.fixture(scope="session")
def tank_bus(build_dir: Path) -> Path:
    exe = build_dir / "bin" / "tank-bus"
    if not exe.exists():
        pytest.fail(f"{exe} is missing: build first (cmake --build {build_dir}) or set TANK_BUILD_DIR")
    return exe
