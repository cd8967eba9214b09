"""Whole `hil run`s with the rig as a vendor's drive and transmitters (scenarios/paper_step_vendor.toml, run inside
scripts/vcan-sandbox): tank-plant sends the levels and the pump feedback in the frames of
protocol/vendor/example_rig.dbc and takes the vendor's command message, tank-controller decodes them through the
[vendor] map of protocol/vendor/example_rig.ini. The PID reaches the unit step's setpoint without a trip, and a
transmitter that goes silent takes the loop to SAFE with the pump command 0. docs/real-rig.md, "A vendor DBC"."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[3]
INI = REPO / "protocol" / "vendor" / "example_rig.ini"

pytestmark = pytest.mark.vcan


def _run(scenario: Path, out: Path, build_dir: Path) -> dict[str, Any]:
    for exe in ("tank-plant", "tank-controller"):
        if not os.access(build_dir / "bin" / exe, os.X_OK):
            pytest.fail(f"{build_dir}/bin/{exe} is missing: build first (scripts/setup)")
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "run", str(scenario), "--out", str(out), "--build-dir", str(build_dir)]
        + ["--no-progress"],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert r.returncode == 0, f"hil run {scenario.name} failed:\n{r.stderr[-4000:]}"
    metrics: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    return metrics


def test_paper_step_through_a_vendor_dbc(tmp_path: Path, build_dir: Path) -> None:
    out = tmp_path / "paper_step_vendor"
    m = _run(REPO / "scenarios" / "paper_step_vendor.toml", out, build_dir)
    log = (out / "controller.log").read_text()
    assert "vendor frames used" in log, log[-3000:]
    assert m["states"]["first_safe_t"] is None and m["states"]["final_state"] == "RUN"
    assert m["states"]["fault_bits_in_operation"] == 0
    (step,) = m["steps"]
    assert step["settled"] and abs(step["yfinal"] - 10.0) < 0.01, step
    assert m["levels"]["max_true_h1_cm"] < 28.0
    print(f"vendor profile: overshoot {step['overshoot_pct']:.2f} %, settling {step['settling_time_s']:.2f} s")


def test_a_silent_vendor_transmitter_is_safe_with_the_pump_off(tmp_path: Path, build_dir: Path) -> None:
    scenario = tmp_path / "vendor_level1_dropout.toml"
    scenario.write_text(
        "\n".join(
            [
                'name = "vendor_level1_dropout"',
                "duration_s = 8.0",
                'profile = "vendor"',
                f"rig_config = {json.dumps(str(INI))}",
                "[plant]",
                "qp_init_cm3s = 95.64",
                "seed = 1",
                "[controller]",
                'algorithm = "pid"',
                "setpoint_cm = 9.0",
                "[[timeline]]",
                "t = 4.0",
                'level1_fault = "dropout"',
                "",
            ]
        )
    )
    m = _run(scenario, tmp_path / "out", build_dir)
    states = m["states"]
    assert states["first_safe_t"] is not None and 4.0 < states["first_safe_t"] <= 4.0 + 0.1 + 0.02, states
    assert states["final_state"] == "SAFE"
    assert states["safe_cause"] == 1 << 0, states  # LEVEL1_TIMEOUT: supervisor.level_timeout after the last frame
    assert states["max_abs_q_cmd_in_safe_cm3s"] == 0.0, states
