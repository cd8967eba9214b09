"""Shared pytest set-up: the generated LCM Python types and the build tree are found through TANK_BUILD_DIR."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("TANK_BUILD_DIR", REPO / "build")).resolve()
sys.path.insert(0, str(BUILD / "lcmtypes" / "python"))
sys.path.insert(0, str(REPO / "scripts"))


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "vcan: needs a CAN bus; runs inside scripts/vcan-sandbox")
    config.addinivalue_line(
        "markers", "realtime: realtime runs; need vcan0 and two CPUs (scripts/vcan-sandbox --kernel qemu)"
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # Bus tests run where a bus exists; elsewhere they are deselected by scripts/test (-m "not vcan"),
    # and a stray direct run says why instead of failing on EAFNOSUPPORT.
    if os.environ.get("TANK_IN_SANDBOX") == "1" or os.path.exists("/sys/class/net/vcan0"):
        return
    skip = pytest.mark.skip(reason="needs vcan0: run through scripts/vcan-sandbox (scripts/test does)")
    for item in items:
        if "vcan" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def build_dir() -> Path:
    return BUILD


@pytest.fixture(scope="session")
def repo_dir() -> Path:
    return REPO
