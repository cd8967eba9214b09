"""End-to-end experiments over vcan0 with the real tank-plant and tank-controller (marker vcan: run inside
scripts/vcan-sandbox, scripts/test does), and, where the bus itself adds nothing the test could see, the same
scenario through tank-sil on the host (the same frames and, bit for bit, the lockstep HIL telemetry:
tests/python/sil). The bands are documented in docs/experiments.md ("Acceptance bands")."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiltools.scenario import RIM1_CM, RIM2_CM
from hiltools.telemetry import read_csv

REPO = Path(__file__).resolve().parents[3]
PERIOD_S = 0.01
SSE_MAX_CM = 0.01
FUZZY_OVERSHOOT_MAX_PCT = 1.0
# The paper's PID gains on the unit step: docs/paper.md gives 35.1 % (no lag) and 51.5 % (Tc = 1 s lag) on
# eq. (26); the nonlinear plant, the derivative filter and the pump limit move it within this band.
PID_OVERSHOOT_BAND_PCT = (15.0, 60.0)
DISTURBANCE_RECOVERY_MAX_S = 60.0
# The slowest controller watchdog (heartbeats, supervisor.heartbeat_timeout) plus two periods.
WATCHDOG_MAX_S = 0.35 + 2 * PERIOD_S
_cache: dict[tuple[str, str, bool], tuple[dict[str, Any], dict[str, np.ndarray]]] = {}


def run(
    scenario: str, controller: str, tmp_root: Path, build_dir: Path, sil: bool = False
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Runs the scenario once per session and controller (over the bus, or through tank-sil with sil); returns
    metrics.json and the telemetry columns."""
    key = (scenario, controller, sil)
    if key not in _cache:
        for exe in ("tank-sil",) if sil else ("tank-plant", "tank-controller"):
            if not os.access(build_dir / "bin" / exe, os.X_OK):
                pytest.fail(f"{build_dir}/bin/{exe} is missing: build first (scripts/setup)")
        out = tmp_root / f"{Path(scenario).stem}-{controller}{'-sil' if sil else ''}"
        r = subprocess.run(
            [
                str(REPO / "scripts" / "hil"),
                "run",
                scenario,
                "--controller",
                controller,
                "--out",
                str(out),
                "--build-dir",
                str(build_dir),
                "--no-progress",
                *(["--sil"] if sil else []),
            ],
            capture_output=True,
            text=True,
            timeout=1200,
        )
        assert r.returncode == 0, f"hil run {scenario} --controller {controller} failed:\n{r.stderr[-4000:]}"
        _cache[key] = (json.loads((out / "metrics.json").read_text()), read_csv(out / "telemetry.csv"))
    return _cache[key]


def demo(scenario: str, controller: str, demo_runs: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """metrics.json and the telemetry columns of one of the demo's runs (the session's `demo_runs`, which the
    golden check reads too: the demo scenarios run once per session)."""
    out = demo_runs / scenario / controller
    return json.loads((out / "metrics.json").read_text()), read_csv(out / "telemetry.csv")


@pytest.fixture(scope="module")
def tmp_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Where the runs go: $TANK_E2E_OUT to keep them for a look (reports, plots), else a pytest temp folder."""
    keep = os.environ.get("TANK_E2E_OUT")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        return Path(keep)
    return tmp_path_factory.mktemp("e2e")


@pytest.mark.vcan
@pytest.mark.parametrize("controller", ["pid", "fuzzy"])
@pytest.mark.parametrize("scenario", ["paper_step", "paper_step_linear"])
def test_paper_step_reaches_the_setpoint(scenario: str, controller: str, demo_runs: Path) -> None:
    m, cols = demo(scenario, controller, demo_runs)
    (step,) = m["steps"]
    assert (step["setpoint_from"], step["setpoint_to"]) == (9.0, 10.0)
    assert abs(step["steady_state_error"]) < SSE_MAX_CM
    assert step["settled"], f"not settled within the window: {step}"
    assert m["states"]["final_state"] == "RUN"
    if controller == "fuzzy":
        assert step["overshoot_pct"] <= FUZZY_OVERSHOOT_MAX_PCT
    else:
        lo, hi = PID_OVERSHOOT_BAND_PCT
        assert lo <= step["overshoot_pct"] <= hi
    assert set(cols["algorithm"]) == {0.0 if controller == "pid" else 1.0}


@pytest.mark.vcan
@pytest.mark.parametrize("controller", ["pid", "fuzzy"])
def test_paper_disturbance_is_rejected(controller: str, demo_runs: Path) -> None:
    m, _ = demo("paper_disturbance", controller, demo_runs)
    applied, removed = m["disturbances"]
    assert applied["change"] == "disturbance.qd2 = -20.0"
    assert applied["peak_deviation_cm"] < 0  # drawing water from tank 2 lowers it
    assert removed["peak_deviation_cm"] > 0
    for d in (applied, removed):
        assert d["effect"], d
        assert d["recovered"], d
        assert d["recovery_time_s"] <= DISTURBANCE_RECOVERY_MAX_S


@pytest.mark.vcan
def test_plant_loss_puts_the_controller_in_safe_with_the_pump_off(tmp_root: Path, build_dir: Path) -> None:
    m, cols = run("plant_loss", "pid", tmp_root, build_dir)
    # The plant dies by its own run.die event at plant time 10 s, before that instant's frames and truth
    # (defect 8 of issue 11: it no longer waits for the runner's recorder to see the time).
    assert m["run"]["plant_killed_at_s"] == 10.0
    t_gone = m["levels"]["last_truth_t"]
    assert 10.0 - PERIOD_S - 1e-9 <= t_gone < 10.0
    t_safe = m["states"]["first_safe_t"]
    assert t_safe is not None and t_gone < t_safe <= t_gone + WATCHDOG_MAX_S
    after = cols["t"] >= t_safe
    assert np.all(cols["q_cmd"][after] == 0.0)
    assert np.all(cols["pump_enable"][after] == 0.0)
    assert np.all(cols["state"][after] == 3.0)
    assert m["states"]["safe_cause"] != 0


@pytest.mark.parametrize(
    ("scenario", "sil"), [("sensor_fault", True), pytest.param("sensor_fault_crc", False, marks=pytest.mark.vcan)]
)
def test_sensor_fault_is_detected(scenario: str, sil: bool, tmp_root: Path, build_dir: Path) -> None:
    m, cols = run(scenario, "pid", tmp_root, build_dir, sil)
    before = cols["t"] < 10.0
    assert np.all(cols["state"][before & (cols["t"] > 5.0)] == 2.0)  # running normally until the fault
    t_safe = m["states"]["first_safe_t"]
    assert t_safe is not None and 10.0 < t_safe <= 10.0 + WATCHDOG_MAX_S
    assert m["states"]["fault_bits_seen"] != 0
    assert np.all(cols["q_cmd"][cols["t"] >= t_safe] == 0.0)


@pytest.mark.vcan
def test_overflow_attempt_never_lets_a_level_over_the_rim(tmp_root: Path, build_dir: Path) -> None:
    m, cols = run("overflow_attempt", "pid", tmp_root, build_dir)
    lv = m["levels"]
    assert lv["max_true_h1_cm"] < RIM1_CM and lv["max_true_h2_cm"] < RIM2_CM
    assert lv["spilled1_cm3"] == 0.0 and lv["spilled2_cm3"] == 0.0
    assert np.nanmax(cols["true_h1"]) < RIM1_CM
    seen = {f["name"].split("(")[-1].rstrip(")"): f["t"] for f in m["states"]["fault_first_seen"]}
    assert "HIGH_HIGH" in seen  # the interlock did act
    # The infeasible HMI requests (25 cm, 19 cm; controller events at 60 s and 62 s) are rejected: the
    # setpoint in use stays at 17 cm.
    assert seen["SETPOINT_REJECTED"] == pytest.approx(60.01, abs=0.011)  # the status after the 60 s period
    assert np.nanmax(cols["setpoint"]) == pytest.approx(17.0)
    assert np.all(cols["setpoint"][cols["t"] >= 5.0] == 17.0)


def test_overflow_attempt_overflows_without_the_interlock(tmp_root: Path, build_dir: Path, tmp_path: Path) -> None:
    # The same attempt with every layer taken away: the high-high level moved to the rim and not predictive, the
    # plausibility checks off (the residual sees the unmeasured 100 cm^3/s inflow) and the independent switches
    # failed (stuck healthy: they never trip): tank 1 spills, so the scenario is a real one.
    text = (REPO / "scenarios" / "overflow_attempt.toml").read_text()
    second = text.index("[[timeline]]", text.index("[[timeline]]") + 1)
    text = (
        text[:second]
        .replace('name = "overflow_attempt"', 'name = "overflow_no_interlock"')
        .replace("duration_s = 110.0", "duration_s = 40.0")
        .replace(
            "[controller]",
            f'[controller]\nset = {{ "supervisor.high_high" = {RIM1_CM!r}, "supervisor.hh_hysteresis" = 0.5, '
            '"supervisor.hh_predict" = false, "plausibility.residual" = false, "plausibility.rate" = false, '
            '"plausibility.frozen" = false, "plausibility.consistency" = false }',
        )
        .replace(
            "[plant]\n", '[plant]\nset = { "switch.fault1" = "stuck_healthy", "switch.fault2" = "stuck_healthy" }\n', 1
        )
    )
    path = tmp_path / "overflow_no_interlock.toml"
    path.write_text(text)
    m, _ = run(str(path), "pid", tmp_root, build_dir, sil=True)
    assert m["levels"]["max_true_h1_cm"] == pytest.approx(RIM1_CM)
    assert m["levels"]["spilled1_cm3"] > 1.0
