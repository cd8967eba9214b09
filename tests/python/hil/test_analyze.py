"""Telemetry tables, CSV and metrics.json writing, and `hil analyze` on synthetic .lcmlog files."""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hiltools import analysis, lcmtypes, report, telemetry
from hiltools.scenario import load

from . import synth

REPO = Path(__file__).resolve().parents[3]
HIL = REPO / "scripts" / "hil"


@pytest.fixture()
def log_with_truth(tmp_path: Path) -> Path:
    p = tmp_path / "synthetic.lcmlog"
    synth.write_log(p, with_truth=True)
    return p


def test_read_log_joins_truth(log_with_truth: Path) -> None:
    tel = telemetry.read_log(log_with_truth)
    assert len(tel) == int(synth.T_END / synth.PERIOD_S)
    assert tel.has_truth and tel.join == "utime"
    assert np.allclose(tel["true_h2"], tel["h2"])
    assert tel["qd2"][tel["t"] >= synth.T_DIST].min() == -20.0
    assert tel.counts[telemetry.CH_STATUS] == len(tel)


def test_csv_round_trip(log_with_truth: Path, tmp_path: Path) -> None:
    tel = telemetry.read_log(log_with_truth)
    out = tmp_path / "telemetry.csv"
    telemetry.write_csv(tel, out)
    with out.open() as f:
        header = next(csv.reader(f))
    for col in (
        "t",
        "setpoint",
        "h1",
        "h2",
        "q_cmd",
        "q_pump_fb",
        "kp",
        "ki",
        "kd",
        "state",
        "state_name",
        "true_h1",
        "true_h2",
        "spilled1",
        "spilled2",
    ):
        assert col in header
    back = telemetry.read_csv(out)
    assert np.array_equal(back["h2"], tel["h2"])  # repr() floats: exact
    assert np.array_equal(back["t"], tel["t"])


def test_analysis_of_known_responses(log_with_truth: Path) -> None:
    tel = telemetry.read_log(log_with_truth)
    m = analysis.analyse(tel, None)
    assert m["signal"] == "truth"
    (step,) = m["steps"]
    assert step["t_step"] == pytest.approx(synth.T_STEP)
    assert (step["setpoint_from"], step["setpoint_to"]) == (9.0, 10.0)
    assert step["t_end"] == pytest.approx(synth.T_DIST, abs=0.02)  # window ends at the disturbance
    assert step["rise_time_s"] == pytest.approx(synth.TAU * math.log(9.0), abs=0.01)
    assert step["settling_time_s"] == pytest.approx(synth.TAU * math.log(50.0), abs=0.01)
    assert step["overshoot_pct"] == pytest.approx(0.0, abs=1e-3)  # yfinal is a mean: a hair below the last value
    assert abs(step["steady_state_error"]) < 1e-4
    assert step["iae"] == pytest.approx(synth.TAU, rel=1e-3)
    (dist,) = m["disturbances"]  # found from the truth's qd2 column
    assert dist["t_start"] == pytest.approx(synth.T_DIST)
    assert dist["peak_deviation_cm"] == pytest.approx(synth.DIST_PEAK, abs=1e-4)
    assert dist["peak_time_s"] == pytest.approx(synth.DIST_T_PEAK, abs=0.02)
    assert dist["recovered"] and dist["recovery_time_s"] > synth.DIST_T_PEAK
    assert m["states"]["final_state"] == "RUN"


def test_scenario_gives_disturbance_times(log_with_truth: Path) -> None:
    tel = telemetry.read_log(log_with_truth)
    m = analysis.analyse(tel, load("paper_disturbance"))  # its qd2 events are at 10 s and 70 s
    assert [d["t_start"] for d in m["disturbances"]] == [10.0, 70.0]
    assert m["steps"][0]["t_end"] == pytest.approx(10.0, abs=0.02)  # the step at 5 s lasts to the next event


def test_rig_log_without_truth_uses_measured_level(tmp_path: Path) -> None:
    p = tmp_path / "rig.lcmlog"
    synth.write_log(p, with_truth=False, noise=0.002, safe_at=70.0)
    tel = telemetry.read_log(p)
    assert not tel.has_truth and tel.join == "none"
    assert np.all(np.isnan(tel["true_h2"]))
    m = analysis.analyse(tel, None)
    assert m["signal"] == "measured"
    assert m["disturbances"] == []  # nothing says when a load changed
    (step,) = m["steps"]
    assert step["rise_time_s"] == pytest.approx(synth.TAU * math.log(9.0), abs=0.05)
    assert m["states"]["first_safe_t"] == pytest.approx(70.0)
    assert m["states"]["fault_bits_seen"] == 0x10
    with pytest.raises(ValueError, match=f"no {lcmtypes.CH_TRUTH}"):
        analysis.analyse(tel, None, signal="truth")


def test_write_outputs(log_with_truth: Path, tmp_path: Path) -> None:
    tel = telemetry.read_log(log_with_truth)
    out = tmp_path / "out"
    result = report.write_outputs(tel, None, out, {"log": "x", "files": {}}, "synthetic")
    for name in ("telemetry.csv", "metrics.json", "report.md", "overview.png", "step_1.png", "disturbance_1.png"):
        assert (out / name).stat().st_size > 0, name
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["steps"][0]["rise_time_s"] == pytest.approx(result["steps"][0]["rise_time_s"])
    for key in (
        "t_step",
        "overshoot_pct",
        "rise_time_s",
        "settling_time_s",
        "steady_state_error",
        "iae",
        "ise",
        "itae",
        "control_effort_cm3",
    ):
        assert key in saved["steps"][0]
    for key in ("t_start", "peak_deviation_cm", "recovery_time_s"):
        assert key in saved["disturbances"][0]
    text = (out / "report.md").read_text()
    assert "| t step, s |" in text and "![Step 1](step_1.png)" in text


def test_analyze_command(log_with_truth: Path, tmp_path: Path) -> None:
    out = tmp_path / "analysis"
    r = subprocess.run([str(HIL), "analyze", str(log_with_truth), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "1 step(s), 1 disturbance(s)" in r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["steps"][0]["settling_time_s"] == pytest.approx(synth.TAU * math.log(50.0), abs=0.01)


def test_analyze_reports_missing_and_empty_logs(tmp_path: Path) -> None:
    r = subprocess.run([str(HIL), "analyze", str(tmp_path / "none.lcmlog")], capture_output=True, text=True)
    assert r.returncode == 2 and "no such file" in r.stderr
    import lcm

    empty = tmp_path / "empty.lcmlog"
    log = lcm.EventLog(str(empty), "w", overwrite=True)
    log.write_event(1, "OTHER", b"x")
    log.close()
    r = subprocess.run([str(HIL), "analyze", str(empty)], capture_output=True, text=True)
    assert r.returncode == 1 and f"no {lcmtypes.CH_STATUS} messages" in r.stderr
