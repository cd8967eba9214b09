"""The independent high-high switch over vcan0 with the real tank-plant and tank-controller (run inside
scripts/vcan-sandbox). scenarios/level_switch_trip.toml: both level sensors freeze silently at t = 5 s and the
setpoint steps to 15 cm, so the controller commands the pump limit while its own interlock sees nothing; the
switch of tank 1 (true level, 29.3 cm) must stop the pump through the drive's hard-wired input and both levels
must stay below the rim. docs/level_switch.md."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hiltools.scenario import RIM1_CM, RIM2_CM
from hiltools.telemetry import read_csv

REPO = Path(__file__).resolve().parents[3]
TRIP1_CM = 29.3  # switch.trip1 default (docs/config-plant.md)
# The switch debounce (20 ms), the LEVEL_SWITCH frame going out on the change, the controller's next period and
# the alignment of the plant truth with the controller rows.
REPORT_MAX_S = 0.1

pytestmark = pytest.mark.vcan


def hh_switch_bit(build_dir: Path) -> int:
    sys.path.insert(0, str(build_dir / "lcmtypes" / "python"))
    from tankhil import controller_status_t  # generated at build time

    return int(controller_status_t.FAULT_HH_SWITCH)


@pytest.fixture(scope="module")
def switch_run(tmp_path_factory: pytest.TempPathFactory, build_dir: Path) -> tuple[dict, dict[str, np.ndarray], Path]:
    for exe in ("tank-plant", "tank-controller"):
        if not os.access(build_dir / "bin" / exe, os.X_OK):
            pytest.fail(f"{build_dir}/bin/{exe} is missing: build first (scripts/setup)")
    out = tmp_path_factory.mktemp("switch") / "level_switch_trip"
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "run",
            str(REPO / "scenarios" / "level_switch_trip.toml"),
            "--out",
            str(out),
            "--build-dir",
            str(build_dir),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert r.returncode == 0, f"hil run level_switch_trip failed:\n{r.stderr[-4000:]}"
    return json.loads((out / "metrics.json").read_text()), read_csv(out / "telemetry.csv"), out


def test_the_switch_stops_the_pump_below_the_rim(switch_run: tuple[dict, dict[str, np.ndarray], Path]) -> None:
    m, cols, _ = switch_run
    t = cols["t"]
    # Blind controller: the level readings stay frozen while the true H1 rises to the switch point.
    assert np.all(cols["state"][(t > 1.0) & (t < 5.0)] == 2.0)
    assert np.nanmax(cols["q_cmd"][t > 5.0]) >= 299.0  # the controller asks for the pump limit
    above = np.nonzero(cols["true_h1"] >= TRIP1_CM)[0]
    assert above.size > 0, "true H1 never reached the switch point: the scenario does not test the switch"
    t_switch = t[above[0]]
    # The drive's own flow command (the plant's truth) is 0 from the debounce on, whatever the controller says.
    after = t >= t_switch + 0.05
    assert np.all(cols["true_q_cmd"][after] == 0.0)
    lv = m["levels"]
    assert lv["max_true_h1_cm"] < RIM1_CM and lv["max_true_h2_cm"] < RIM2_CM
    assert lv["spilled1_cm3"] == 0.0 and lv["spilled2_cm3"] == 0.0


def test_the_controller_reports_hh_switch(
    switch_run: tuple[dict, dict[str, np.ndarray], Path], build_dir: Path
) -> None:
    m, cols, out = switch_run
    t = cols["t"]
    t_switch = t[np.nonzero(cols["true_h1"] >= TRIP1_CM)[0][0]]
    t_safe = m["states"]["first_safe_t"]
    assert t_safe is not None and t_switch < t_safe <= t_switch + REPORT_MAX_S
    assert m["states"]["safe_cause"] == hh_switch_bit(build_dir)
    assert np.all(cols["q_cmd"][t >= t_safe] == 0.0)
    log = (out / "controller.log").read_text()
    assert "RUN -> SAFE (cause HH_SWITCH" in log
