"""hil autotune: the controller's result line, the config file it writes, the generated scenario, and one run
over vcan0 (marked vcan: scripts/vcan-sandbox)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from hiltools import autotune
from hiltools import scenario as sc

REPO = Path(__file__).resolve().parents[3]

LINE = (
    "t=60.020 s: autotune done: ku=90.5 tu_s=11.44 a_cm=0.5628 peak_cm=0.5602 d_cm3s=40 eps_cm=0.1 phi_deg=10.2 "
    "bias_cm3s=95.75 y0_cm=9 cycles=4 duration_s=52 fopdt=1 k=0.188 tau_s=30.9 theta_s=2.64 ku180=101.2 "
    "tu180_s=10.23 zn=54.3,9.49,77.7 tl=41.1,1.63,75.1 simc=31.2,1.47,0"
)


def test_parse_result_line() -> None:
    r = autotune.parse_log("t=0.000 s: INIT -> WAIT_FOR_NODES\n" + LINE + "\n")
    assert r.values["ku"] == pytest.approx(90.5)
    assert r.values["tu_s"] == pytest.approx(11.44)
    assert r.gains["zn"] == (54.3, 9.49, 77.7)
    assert r.gains["simc"][2] == 0.0
    keys = autotune.config_keys(r, "tl")
    assert keys == {"control.algorithm": "pid", "pid.kp": "41.1", "pid.ki": "1.63", "pid.kd": "75.1"}


def test_parse_failure_and_missing() -> None:
    with pytest.raises(autotune.AutotuneError, match="no autotune result"):
        autotune.parse_log("t=0.000 s: INIT -> WAIT_FOR_NODES\n")
    with pytest.raises(autotune.AutotuneError, match="without a limit cycle"):
        autotune.parse_log(
            LINE + "\nt=900 s: autotune ended without a result: relay test ended without a limit cycle\n"
        )


def test_config_file_round_trip_into_a_scenario(tmp_path: Path) -> None:
    r = autotune.parse_log(LINE)
    path = tmp_path / "gains.ini"
    autotune.write_config(path, autotune.config_keys(r, "zn"), ["from a test"])
    text = path.read_text()
    assert "[pid]" in text and "kp = 54.3" in text and text.startswith("; from a test")
    s = autotune.with_controller_config(sc.load("paper_step").with_overrides(algorithm="fuzzy"), path)
    assert s.algorithm == "pid"
    assert s.controller_set["pid.kp"] == "54.3"
    assert s.controller_set["pid.kd"] == "77.7"


def test_generated_scenario_is_valid(tmp_path: Path) -> None:
    path = tmp_path / "a.toml"
    path.write_text(autotune.scenario_text(9.0, 120.0, "lockstep", "nonlinear", {"autotune.hysteresis": "0.05"}))
    s = sc.load(str(path))
    assert s.setpoint_cm == 9.0
    assert s.h1_init_cm == pytest.approx(13.601, abs=1e-3)
    assert s.qp_init_cm3s == pytest.approx(95.64, abs=0.01)
    assert s.controller_set["control.mode"] == "autotune"
    assert s.controller_set["autotune.hysteresis"] == "0.05"


def test_bump_test_scenario_translates_to_manual_events() -> None:
    s = sc.load("bump_test")
    assert s.controller_set["control.mode"] == "manual"
    assert s.events_file_text("controller").splitlines()[1:] == ["20.0 manual.q 105.64", "170.0 manual.q 95.64"]


def test_bad_h2_is_refused() -> None:
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "autotune", "--h2", "40", "--no-sandbox"], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert "--h2 40: must be in 0.5 .. 19 cm" in r.stderr


@pytest.mark.vcan
def test_autotune_over_vcan(tmp_path: Path, build_dir: Path) -> None:
    """One relay test at H2 = 9 cm over CAN (lockstep, default sensor noise): Ku and Tu within 5 % of the
    describing-function prediction for the same relay (docs/autotune.md: 93.1 and 11.30 s for d = 40 cm^3/s,
    eps = 0.1 cm), and a config file that hil run takes."""
    for exe in ("tank-plant", "tank-controller"):
        if not os.access(build_dir / "bin" / exe, os.X_OK):
            pytest.fail(f"{build_dir}/bin/{exe} is missing: build first (scripts/setup)")
    out = tmp_path / "gains.ini"
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "autotune",
            "--h2",
            "9",
            "--out",
            str(out),
            "--results",
            str(tmp_path / "run"),
            "--build-dir",
            str(build_dir),
            "--duration",
            "150",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert r.returncode == 0, f"hil autotune failed:\n{r.stderr[-4000:]}"
    res = autotune.parse_log((tmp_path / "run" / "controller.log").read_text())
    assert res.values["ku"] == pytest.approx(93.14, rel=0.05)
    assert res.values["tu_s"] == pytest.approx(11.30, rel=0.05)
    keys = autotune.read_config(out)
    assert float(keys["pid.kp"]) == pytest.approx(0.6 * res.values["ku"], rel=1e-4)
