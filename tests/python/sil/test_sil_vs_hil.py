"""The core acceptance of SIL: a lockstep HIL run over vcan0 and a SIL run of the same scenario and seed give the
same telemetry.csv, byte for byte, except the wall-clock column the golden check masks (compute_time_us).

Runs inside scripts/vcan-sandbox (marker vcan). The HIL runs wait 10 s for the plant instead of 0.2 s (as the
golden check's copies do), so that a loaded machine cannot turn a slow period into a lockstep timeout; SIL runs
the same copies."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest
from conftest import PATIENT_LOCKSTEP

from .conftest import REPO, hil_run

pytestmark = pytest.mark.vcan


@pytest.mark.parametrize(("scenario", "controller"), [("paper_step", "pid"), ("paper_disturbance", "fuzzy")])
def test_sil_equals_hil(scenario: str, controller: str, golden: ModuleType, build_dir: Path, tmp_path: Path) -> None:
    text = (REPO / "scenarios" / f"{scenario}.toml").read_text()
    path = tmp_path / f"{scenario}.toml"
    path.write_text(text.replace("\n[controller]\n", PATIENT_LOCKSTEP, 1))
    hil_run(path, tmp_path / "hil", build_dir, "--controller", controller, "--no-sandbox", timeout=900)
    hil_run(path, tmp_path / "sil", build_dir, "--controller", controller, "--sil")
    hil = golden.fingerprint(tmp_path / "hil" / "telemetry.csv")
    sil = golden.fingerprint(tmp_path / "sil" / "telemetry.csv")
    assert golden.compare(f"{scenario}/{controller}", hil, sil) == []
    assert hil["file"] == sil["file"]
