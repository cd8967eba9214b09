"""model.kind = fmu over vcan0 with the real tank-plant and tank-controller (inside scripts/vcan-sandbox,
docs/fmi.md): the PID runs a whole `hil run` on the three-tank FMI 3.0 test plant; our exported FMI 2.0 FMU
behind the nodes gives the run of the builtin model; a step the FMU fails stops the plant cleanly and the
controller goes SAFE; the plant runs an FMU in realtime and scaled time too."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiltools.telemetry import read_csv

from .fmu_plants import THREE_TANKS_REST, our_fmu_keys, set_args, three_tanks_keys, write_step_scenario

REPO = Path(__file__).resolve().parents[3]
# controller_status_t.FAULT_LOCKSTEP_TIMEOUT: a loaded machine (the sandbox has one CPU) can stall the plant past
# the 0.2 s wall-clock lockstep timeout for a few periods; that is load, not the FMU (docs/fmi.md).
FAULT_LOCKSTEP_TIMEOUT = 0x200000
pytestmark = pytest.mark.vcan


def hil_run(scenario: Path, out: Path, build_dir: Path) -> tuple[int, dict[str, Any], dict[str, np.ndarray]]:
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "run", str(scenario), "--out", str(out), "--build-dir", str(build_dir),
         "--no-progress"],
        capture_output=True, text=True, timeout=1200, check=False,
    )  # fmt: skip
    assert (out / "metrics.json").exists(), f"hil run {scenario.name} wrote no metrics:\n{r.stderr[-4000:]}"
    return r.returncode, json.loads((out / "metrics.json").read_text()), read_csv(out / "telemetry.csv")


def test_pid_runs_the_three_tank_fmu(build_dir: Path, tmp_path: Path) -> None:
    rest = THREE_TANKS_REST
    scenario = write_step_scenario(
        tmp_path / "three.toml",
        "fmu_three_tanks",
        three_tanks_keys(build_dir),
        rest["h1"],
        rest["h2"],
        rest["qp"],
        60.0,
    )
    rc, m, tel = hil_run(scenario, tmp_path / "run", build_dir)
    assert rc == 0, m["run"]["problems"]
    assert m["states"]["final_state"] == "RUN" and m["states"]["first_safe_t"] is None
    assert m["states"]["fault_bits_in_operation"] & ~FAULT_LOCKSTEP_TIMEOUT == 0
    step = m["steps"][0]
    print(f"three tanks over CAN: overshoot {step['overshoot_pct']:.1f} %, settling {step['settling_time_s']:.1f} s")
    assert step["settled"] and abs(step["steady_state_error"]) < 0.01
    assert float(np.max(tel["true_h1"])) > 14.0  # the upper tank (LEVEL1) moved with the pump


def test_our_fmu_on_the_bus_equals_the_builtin_model(build_dir: Path, tmp_path: Path) -> None:
    """The emulator steps the FMU exactly as its builtin model (one CVODE advance per period): same run."""
    runs = {}
    for name, keys in (("builtin", {}), ("fmu", our_fmu_keys(build_dir))):
        scenario = write_step_scenario(tmp_path / f"{name}.toml", f"round_trip_{name}", keys, 13.6, 9.0, 95.64, 30.0)
        rc, m, tel = hil_run(scenario, tmp_path / name, build_dir)
        assert rc == 0, m["run"]["problems"]
        runs[name] = tel
    n = min(len(runs["builtin"]["true_h2"]), len(runs["fmu"]["true_h2"]))
    assert n >= 2900
    diff = max(float(np.max(np.abs(runs["builtin"][c][:n] - runs["fmu"][c][:n]))) for c in ("true_h1", "true_h2"))
    q_diff = float(np.max(np.abs(runs["builtin"]["q_cmd"][:n] - runs["fmu"]["q_cmd"][:n])))
    print(f"bus round trip: max |dH| = {diff:.3g} cm, max |dq_cmd| = {q_diff:.3g} cm^3/s")
    assert diff < 1e-9 and q_diff < 1e-6


def test_a_failing_fmu_step_stops_the_plant_cleanly(build_dir: Path, tmp_path: Path) -> None:
    """The step the FMU fails at 15 s: the plant publishes its last truth at 15 s and exits 1 with the FMU's own
    message (that EMCY_PUMP goes out last and nothing after it: tests/unit/fmu/test_fmu_runner.c, deterministic;
    candump's last lines can be lost when hil run stops it). The controller's way to SAFE from there (sensor and
    feedback timeouts) is its own tested behaviour; hil run stops it as soon as the plant has gone, so whether
    the run still records the SAFE transition (0.1 s of controller time later) depends on the wall clock:
    checked when it does."""
    rest = THREE_TANKS_REST
    keys = {**three_tanks_keys(build_dir), "model.fmu_start": "fail.at=15"}
    scenario = write_step_scenario(tmp_path / "fail.toml", "fmu_fails", keys, rest["h1"], rest["h2"], rest["qp"], 25.0)
    rc, m, _ = hil_run(scenario, tmp_path / "run", build_dir)
    assert rc != 0
    problems = "\n".join(m["run"]["problems"])
    assert "tank-plant stopped unexpectedly" in problems and "(exit status 1)" in problems, problems
    assert "fmi3DoStep: injected failure at t = 15 s" in problems, problems
    assert abs(m["levels"]["last_truth_t"] - 15.0) < 0.015
    first_safe = m["states"]["first_safe_t"]
    print(f"failing FMU: first SAFE at {first_safe} s")
    assert first_safe is None or 15.0 < first_safe < 15.6, m["states"]


@pytest.mark.parametrize("mode", ["realtime", "scaled"])
@pytest.mark.parametrize("plant", ["coupled_tanks.fmu", "three_tanks.fmu"])
def test_plant_steps_an_fmu_in_realtime_and_scaled_time(mode: str, plant: str, build_dir: Path) -> None:
    keys = our_fmu_keys(build_dir, plant) if plant != "three_tanks.fmu" else three_tanks_keys(build_dir)
    duration = "1" if mode == "realtime" else "5"
    cmd = [str(build_dir / "bin" / "tank-plant"), "--iface", "vcan0", "--time", mode, "--scale", "10"]
    cmd += ["--duration", duration, "--h1", "13.5", "--h2", "9", *set_args(keys)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False, env={**os.environ})
    assert r.returncode == 0, r.stderr
