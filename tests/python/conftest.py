"""Shared pytest set-up: the generated LCM Python types and the build tree are found through TANK_BUILD_DIR."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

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


@pytest.fixture(scope="session")
def golden() -> ModuleType:
    """tests/golden/golden.py as a module (it is a script, not a package)."""
    spec = importlib.util.spec_from_file_location("golden", REPO / "tests" / "golden" / "golden.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# A lockstep period waits time.lockstep_timeout (0.2 s) of wall clock for the plant before it advances without
# data; a busy machine can stall the plant that long, which changes the run for reasons that are not the code's.
# The copies the demo runs use wait 10 s instead: without a stall the runs are the demo's to the byte.
PATIENT_LOCKSTEP = '\n[controller]\nset = { "time.lockstep_timeout" = 10.0 }\n'


def _patient(text: str) -> str:
    """text with time.lockstep_timeout = 10 s in its [controller] set table (added to one it already has)."""
    start = text.index("\n[controller]\n")
    end = text.find("\n[", start + 1)
    section = text[start : end if end >= 0 else len(text)]
    if "\nset = { " in section:
        patched = section.replace("\nset = { ", '\nset = { "time.lockstep_timeout" = 10.0, ', 1)
        return text[:start] + patched + text[start + len(section) :]
    return text.replace("\n[controller]\n", PATIENT_LOCKSTEP, 1)


@pytest.fixture(scope="session")
def demo_runs(golden: ModuleType, build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo's 8 lockstep runs (golden.SCENARIOS x pid, fuzzy), made once per session by `hil compare`:
    the golden check and the end-to-end bands read the same runs. Returns the folder (SCENARIO/CONTROLLER/)."""
    folder = tmp_path_factory.mktemp("demo")
    paths = []
    for name in golden.SCENARIOS:
        text = (REPO / "scenarios" / f"{name}.toml").read_text()
        assert "\n[controller]\n" in text and "time.lockstep_timeout" not in text, name
        (folder / f"{name}.toml").write_text(_patient(text))
        paths.append(str(folder / f"{name}.toml"))
    out = folder / "runs"
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "compare", *paths, "--out", str(out), "--build-dir", str(build_dir)],
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert r.returncode == 0, f"hil compare failed:\n{r.stderr[-4000:]}"
    return out
