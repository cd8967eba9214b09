"""The core acceptance of SIL: a lockstep HIL run over vcan0 and a SIL run of the same scenario and seed give the
same telemetry.csv, byte for byte, except the wall-clock column the golden check masks (compute_time_us).

Runs inside scripts/vcan-sandbox (marker vcan). The HIL side is the session's demo runs (`demo_runs`: the 8
lockstep runs the golden check reads too, made from copies that wait 10 s for the plant instead of 0.2 s, so
that a loaded machine cannot turn a slow period into a lockstep timeout); SIL runs the same copies."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest

from .conftest import hil_run

pytestmark = pytest.mark.vcan


@pytest.mark.parametrize(("scenario", "controller"), [("paper_step", "pid"), ("paper_disturbance", "fuzzy")])
def test_sil_equals_hil(
    scenario: str, controller: str, golden: ModuleType, demo_runs: Path, build_dir: Path, tmp_path: Path
) -> None:
    copy = demo_runs.parent / f"{scenario}.toml"
    assert copy.is_file(), f"{copy}: the demo_runs fixture writes the scenario copies its runs used"
    hil_run(copy, tmp_path / "sil", build_dir, "--controller", controller, "--sil")
    hil = golden.fingerprint(demo_runs / scenario / controller / "telemetry.csv")
    sil = golden.fingerprint(tmp_path / "sil" / "telemetry.csv")
    assert golden.compare(f"{scenario}/{controller}", hil, sil) == []
    assert hil["file"] == sil["file"]
