"""The controller's pump curve ([pump] dead_band, curve_cmd, curve_flow; docs/real-rig.md) against an emulated
drive with a dead band of 25 cm^3/s and the curve hil commission's test injects (tests/python/hil/
test_commission_vcan.py). Without the controller's curve the loop carries the drive's error as an offset
between what it commands and what flows, and a command inside the dead band trips PUMP_FEEDBACK; with it,
neither. SIL on the host (tank-sil, lockstep)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from .conftest import hil_run

DRIVE = '"pump.dead_band" = "25", "pump.curve_cmd" = "0,100,200,300", "pump.curve_flow" = "0,88,190,280"'
PUMP_FEEDBACK = 0x200


def scenario(tmp_path: Path, name: str, h2_cm: float, controller_set: str, duration_s: float) -> Path:
    """A steady start at h2_cm (the corrected model's H1 and pump flow, docs/paper.md) on the off-nominal
    drive; controller_set: the controller's extra keys (TOML table body, may be empty)."""
    h1 = h2_cm * 13.60 / 9.0
    qp = 95.64 * (h2_cm / 9.0) ** 0.5
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\ndescription = "off-nominal drive"\nduration_s = {duration_s}\n\n'
        '[time]\nmode = "lockstep"\nperiod_s = 0.01\n\n'
        f'[plant]\nmodel = "nonlinear"\nh1_init_cm = {h1:.4f}\nh2_init_cm = {h2_cm}\nqp_init_cm3s = {qp:.2f}\n'
        'seed = 1\nset = { "level1.noise_std" = 0.0, "level2.noise_std" = 0.0, "level1.quant" = 0.0, '
        f'"level2.quant" = 0.0, {DRIVE} }}\n\n'
        f'[controller]\nalgorithm = "pid"\nsetpoint_cm = {h2_cm}\nset = {{ {controller_set} }}\n'
    )
    return path


def run(tmp_path: Path, build_dir: Path, name: str, h2_cm: float, controller_set: str, duration_s: float) -> Path:
    out = tmp_path / f"{name}-out"
    hil_run(scenario(tmp_path, name, h2_cm, controller_set, duration_s), out, build_dir, "--sil")
    return out


@pytest.mark.parametrize("with_curve", [False, True])
def test_a_command_inside_the_dead_band(tmp_path: Path, build_dir: Path, with_curve: bool) -> None:
    # Manual 20 cm^3/s: inside the drive's dead band as a command, deliverable (22 at the dead band) as a flow.
    keys = '"control.mode" = "manual", "manual.q" = 20' + (f", {DRIVE}" if with_curve else "")
    out = run(tmp_path, build_dir, "manual", 0.5, keys, 20.0)
    states = json.loads((out / "metrics.json").read_text())["states"]
    if with_curve:
        assert states["final_state"] == "RUN" and states["first_safe_t"] is None, states
        # The nearer deliverable flow: the drive runs at its dead band, 22 cm^3/s.
        rows = list(csv.DictReader((out / "telemetry.csv").open()))
        assert float(rows[-1]["q_pump_fb"]) == pytest.approx(22.0, abs=0.5)
    else:
        # pump.fb_time 1 s after the lagged command has left the feedback (0) by more than the tolerance.
        assert states["safe_cause"] == PUMP_FEEDBACK and 1.0 < states["first_safe_t"] < 5.0, states


@pytest.mark.parametrize("with_curve", [False, True])
def test_closed_loop_offset(tmp_path: Path, build_dir: Path, with_curve: bool) -> None:
    out = run(tmp_path, build_dir, "loop", 9.0, DRIVE if with_curve else "", 40.0)
    rows = list(csv.DictReader((out / "telemetry.csv").open()))
    late = [r for r in rows if float(r["t"]) >= 30.0]
    assert all(r["state_name"] == "RUN" for r in late)
    h2 = sum(float(r["h2"]) for r in late) / len(late)
    offset = sum(float(r["q_cmd"]) - float(r["q_pump_fb"]) for r in late) / len(late)
    assert h2 == pytest.approx(9.0, abs=0.02)
    # The drive delivers 84.1 for a command of 95.6: the loop without the curve commands 11 cm^3/s more than
    # flows (what its models and checks believe the pump does); with the curve the two agree.
    if with_curve:
        assert abs(offset) < 1.0, offset
    else:
        assert offset > 8.0, offset
