"""The fault campaign over vcan0 with the real executables (inside scripts/vcan-sandbox; label vcan): the CI
subset of scenarios/campaign/ must meet every [expect] bound, and timed actions land on their period under load
(defect 8 of issue 11)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiltools.telemetry import read_csv

REPO = Path(__file__).resolve().parents[3]
PERIOD_S = 0.01
pytestmark = pytest.mark.vcan


def _hil(args: list[str], timeout: float = 1200) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(REPO / "scripts" / "hil"), *args, "--no-progress"], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def ci_campaign(tmp_path_factory: pytest.TempPathFactory, build_dir: Path) -> dict[str, Any]:
    keep = os.environ.get("TANK_E2E_OUT")
    out = Path(keep) / "campaign-ci" if keep else tmp_path_factory.mktemp("campaign")
    r = _hil(["campaign", "--subset", "ci", "--jobs", "1", "--out", str(out), "--build-dir", str(build_dir)])
    assert r.returncode in (0, 1), f"hil campaign could not run:\n{r.stderr[-4000:]}"
    data: dict[str, Any] = json.loads((out / "campaign.json").read_text())
    return data


# The rows that need the bus or the processes: a forger on the bus (tank-bus inject) and the plant process
# dying. Every row tank-sil can run (the rest of this slice too) runs on the host with --off-nominal
# (test_campaign.py): the same frames, and bit for bit the lockstep HIL telemetry (tests/python/sil).
CI_ROWS = ["level2_forged", "plant_killed"]


@pytest.mark.parametrize("name", CI_ROWS)
def test_ci_row_meets_its_bounds(name: str, ci_campaign: dict[str, Any]) -> None:
    row = next(r for r in ci_campaign["rows"] if r["scenario"] == name)
    assert row["meets"], f"{name}: " + "; ".join(row["failures"])


def _burn() -> list[subprocess.Popen[bytes]]:
    """Two busy processes: the sandbox's one CPU is shared three ways, the recorder falls behind."""
    return [subprocess.Popen(["sh", "-c", "while :; do :; done"]) for _ in range(2)]


def test_timed_actions_land_on_their_period_under_load(tmp_path: Path, build_dir: Path) -> None:
    scen = tmp_path / "timed.toml"
    scen.write_text(
        'name = "timed"\nduration_s = 3.0\n[plant]\nqp_init_cm3s = 95.64\n'
        "[[timeline]]\nt = 1.0\ncommand_setpoint_cm = 10.0\n"
        "[[timeline]]\nt = 2.0\nkill_plant = true\n"
    )
    hogs = _burn()
    try:
        r = _hil(["run", str(scen), "--out", str(tmp_path / "out"), "--build-dir", str(build_dir)], timeout=600)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert r.returncode == 0, r.stderr[-4000:]
    cols = read_csv(tmp_path / "out" / "telemetry.csv")
    t, sp = cols["t"], cols["setpoint"]
    # The HMI setpoint is an event of the period of t = 1 s (applied before its step): that status shows it.
    # Sent by the runner over LCM when its recorder saw 1 s (before the fix) it came 1 to 100+ periods late.
    first = float(t[np.argmax(sp > 9.5)])
    assert abs(first - 1.0) < 1e-6, first
    # The plant's last truth (its own TANK_PLANT_TRUTH, not the joined column) is the instant before its death.
    last_truth = json.loads((tmp_path / "out" / "metrics.json").read_text())["levels"]["last_truth_t"]
    assert 2.0 - PERIOD_S - 1e-9 <= last_truth < 2.0, last_truth
