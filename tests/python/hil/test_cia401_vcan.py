"""A whole `hil run` with the rig as a CANopen CiA 401 I/O module (scenarios/paper_step_cia401.toml, run inside
scripts/vcan-sandbox): tank-plant answers as the module (cia401_node), tank-controller's CANopen master configures
and starts it, and the PID reaches the unit step's setpoint without a trip. docs/real-rig.md."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]

pytestmark = pytest.mark.vcan


def test_paper_step_through_a_cia401_module(tmp_path: Path, build_dir: Path) -> None:
    for exe in ("tank-plant", "tank-controller"):
        if not os.access(build_dir / "bin" / exe, os.X_OK):
            pytest.fail(f"{build_dir}/bin/{exe} is missing: build first (scripts/setup)")
    out = tmp_path / "paper_step_cia401"
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "run",
            str(REPO / "scenarios" / "paper_step_cia401.toml"),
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
    assert r.returncode == 0, f"hil run paper_step_cia401 failed:\n{r.stderr[-4000:]}"
    log = (out / "controller.log").read_text()
    assert "CiA 401 node 32: configured (18 SDO writes), NMT start sent" in log, log[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["states"]["first_safe_t"] is None and m["states"]["final_state"] == "RUN"
    assert m["states"]["fault_bits_in_operation"] == 0
    (step,) = m["steps"]
    assert step["settled"] and abs(step["yfinal"] - 10.0) < 0.01
    assert m["levels"]["max_true_h1_cm"] < 28.0
