"""hil shootout: the table, the sentences, the Pareto front and the generated scenarios on synthetic metrics
(host), and one vcan slice end to end (one scenario, every controller, nonlinear rig)."""

from __future__ import annotations

import json
import math
import subprocess
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiltools import shootout as so
from hiltools.scenario import parse

REPO = Path(__file__).resolve().parents[3]


def step(os_: float, settle: float | None, tv: float = 100.0, sat: float = 0.0) -> dict[str, Any]:
    return {
        "overshoot_pct": os_,
        "settling_time_s": settle,
        "rise_time_s": 3.0,
        "recovery_time_s": None,
        "peak_deviation_cm": None,
        "iae": 1.0,
        "tv_cm3s": tv,
        "q_std_cm3s": None,
        "sat_s": sat,
        "interlock_s": 0.0,
        "measured": True,
    }


def drain(rec: float | None, peak: float) -> dict[str, Any]:
    return {**step(0.0, None), "overshoot_pct": None, "recovery_time_s": rec, "peak_deviation_cm": peak}


def rest(std: float, tv: float) -> dict[str, Any]:
    return {**step(0.0, None), "overshoot_pct": None, "q_std_cm3s": std, "tv_cm3s": tv}


STEP = so.Row("s", "step 9 -> 10 cm", "step")
DRAIN = so.Row("d", "drain", "drain")
REST = so.Row("r", "noise at rest", "rest")


def test_step_sentence_prefers_the_fastest_within_one_percent_overshoot() -> None:
    res = {"A": step(12.0, 8.0, sat=1.5), "B": step(0.4, 14.0), "C": step(0.9, 11.0), "D": step(0.0, None)}
    s = so.step_sentence("step", res)
    assert s.startswith("step: best is C, the fastest to settle within 1 % overshoot (11.0 s, 0.90 %")
    assert "A settles sooner (8.0 s) but overshoots 12.00 %" in s
    assert "D did not settle" in s
    assert "largest overshoot: A (12.0 %, its pump command at a limit for 1.50 s)" in s


def test_step_sentence_names_the_interlock() -> None:
    a, b = step(0.2, 13.0), step(0.1, 20.0)
    a["interlock_s"] = 1.27
    s = so.step_sentence("5 -> 15", {"A": a, "B": b})
    assert "best is A" in s and "A drove tank 1 into the high-high interlock (pump forced off for 1.27 s)" in s


def test_step_sentence_when_every_controller_overshoots() -> None:
    s = so.step_sentence("x", {"A": step(5.0, 9.0), "B": step(3.0, 12.0)})
    assert s.startswith("x: no controller stays within 1 % overshoot; A settles first (9.0 s at 5.00 %)")
    assert "slowest" not in s.split(";")[0]


def test_step_sentence_names_the_slowest_when_all_settled() -> None:
    s = so.step_sentence("x", {"A": step(0.1, 9.0), "B": step(0.2, 12.0), "C": step(0.3, 20.0)})
    assert "best is A" in s and "slowest is C (20.0 s)" in s


def test_drain_sentence() -> None:
    res = {"A": drain(8.0, -0.50), "B": drain(20.0, -0.30), "C": drain(None, -0.9)}
    s = so.drain_sentence("drain", res)
    assert s.startswith("drain: best is A, back within the band first (8.0 s, peak -0.500 cm)")
    assert "slowest to recover is B (20.0 s)" in s
    assert "smallest peak deviation: B (0.300 cm)" in s and "largest: C (0.900 cm)" in s
    assert "C did not get back within the band" in s


def test_rest_sentence_ratio() -> None:
    s = so.rest_sentence("noise", {"A": rest(0.5, 300.0), "B": rest(2.0, 1500.0)})
    assert "quietest pump is A (q_cmd std 0.50 cm^3/s, TV 300" in s
    assert s.endswith("; noisiest is B (std 2.00, TV 1500, 4.0 times the std).")


def test_losses_and_the_pareto_front() -> None:
    table = {
        "s": {"A": step(12.0, 8.0, tv=900.0), "B": step(0.4, 14.0, tv=200.0), "C": step(0.5, 16.0, tv=300.0)},
        "d": {"A": drain(8.0, -0.5), "B": drain(20.0, -0.3), "C": drain(25.0, -0.4)},
    }
    lost = so.losses([STEP, DRAIN], table)
    assert lost["A"] == ["step 9 -> 10 cm (12.0 % overshoot)"]
    assert lost["C"] == ["step 9 -> 10 cm (last)", "drain (last)"]
    assert "B" not in lost
    pts = so.pareto_points([STEP, DRAIN], table)
    assert pts["A"] == {"overshoot_pct": 12.0, "settling_s": 8.0, "recovery_s": 8.0, "tv_cm3s": 900.0}
    # C is beaten by B on every objective; A and B trade overshoot and effort against speed.
    assert so.nondominated(pts) == ["A", "B"]


def test_unsettled_counts_as_infinitely_slow() -> None:
    table = {"s": {"A": step(0.0, None), "B": step(0.0, 10.0)}}
    assert math.isinf(so.pareto_points([STEP], table)["A"]["settling_s"])
    assert so.nondominated(so.pareto_points([STEP], table)) == ["B"]
    assert so.losses([STEP], table)["A"] == ["step 9 -> 10 cm (never reached)"]


def test_versus() -> None:
    assert so.versus(STEP, step(0.5, 10.0), step(0.8, 12.0)) == "better"  # both within 1 %: settling decides
    assert so.versus(STEP, step(0.5, 14.0), step(5.0, 12.0)) == "mixed"
    assert so.versus(STEP, step(0.5, 14.0), step(0.0, 12.0)) == "worse"
    assert so.versus(STEP, step(0.5, 12.1), step(0.0, 12.0)) == "same"  # within 2 %
    assert so.versus(DRAIN, drain(None, -0.5), drain(8.0, -0.6)) == "mixed"
    assert so.versus(REST, rest(1.0, 100.0), rest(2.0, 300.0)) == "better"
    assert so.versus(STEP, step(0.0, 1.0), None) == "not measured"


def test_measure_reads_the_windows_of_a_run() -> None:
    t = np.arange(0.0, 30.0, 0.01)
    q = np.where(t < 10.0, 95.0, np.where(t < 10.5, 300.0, 100.0))
    bits = np.where((t > 12.0) & (t < 12.5), 0x10000 | 0x2, 0x2).astype(float)
    cols = {"t": t, "q_cmd": q, "fault_bits": bits}
    m = {
        "steps": [
            {"t_step": 10.0, "t_end": 30.0, "overshoot_pct": 3.0, "settling_time_s": 7.0, "rise_time_s": 2.0, "iae": 1}
        ],
        "disturbances": [],
    }
    spec = so.Spec("x", "x", 9.0, 30.0, ((10.0, "setpoint_cm", 10.0),), (STEP,), rest_window_s=(0.0, 10.0))
    v = so.measure(STEP, spec, m, cols)
    assert v["measured"] and v["overshoot_pct"] == 3.0 and v["settling_time_s"] == 7.0
    assert v["tv_cm3s"] == pytest.approx(205.0 + 200.0)  # 95 -> 300 at the step (counted), then -> 100
    assert v["sat_s"] == pytest.approx(0.5, abs=0.011)
    assert v["interlock_s"] == pytest.approx(0.5, abs=0.011)  # HIGH_HIGH is 0x10000 (controller_status_t)
    r = so.measure(REST, spec, m, cols)
    assert r["q_std_cm3s"] == pytest.approx(0.0) and r["tv_cm3s"] == pytest.approx(0.0)
    noisy = {"t": t, "q_cmd": 95.0 + np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0), "fault_bits": bits}
    r = so.measure(REST, spec, m, noisy)
    assert r["q_std_cm3s"] == pytest.approx(1.0) and r["tv_cm3s"] == pytest.approx(2.0 * 999)
    assert not so.measure(so.Row("s2", "second", "step", 1), spec, m, cols)["measured"]


def test_table_markdown_says_not_settled() -> None:
    ctrls = [so.paper_pid()]
    md = so.table_markdown("nonlinear", [STEP], ctrls, {"s": {"paper_pid": step(2.0, None)}})
    assert md[2].startswith("| step 9 -> 10 cm | paper PID | 2.00 | not settled | - |")


def test_matrix_cells() -> None:
    ctrls = [so.paper_pid(), so.other_controllers()[0]]
    table = {
        "s": {"paper_pid": step(23.04, 14.78)},
        "d": {"paper_pid": drain(None, -0.84), "scheduled": drain(8.0, -0.5)},
    }
    md = so.matrix_markdown("nonlinear", [STEP, DRAIN], ctrls, table)
    assert md[0] == "| nonlinear plant | paper PID | scheduled PID |"
    assert md[2] == "| step 9 -> 10 cm (overshoot / settling 2 %) | 23.0 % / 14.8 s | no run |"
    assert md[3] == "| drain (recovery / peak) | not recovered / -0.84 cm | 8.0 s / -0.50 cm |"


class FakeModel:
    kind = "sopdt"
    gain_cm_per_cm3s = 0.193
    tau1_s = 15.51
    tau2_s = 2.99
    dead_time_s = 0.807


def test_simc_gains_of_the_identified_model() -> None:
    # Skogestad's SIMC in series form: Kc = tau1 / (k (tau_c + theta)), Ti = min(tau1, 4 (tau_c + theta)),
    # Td = tau2; parallel Kp = Kc (1 + Td/Ti), Ki = Kc/Ti, Kd = Kc Td.
    c1, c2, ff = so.simc_controllers(FakeModel())
    kc = 15.51 / (0.193 * 2 * 0.807)
    ti = min(15.51, 4 * 2 * 0.807)
    assert float(c1.sets["pid.kp"]) == pytest.approx(kc * (1 + 2.99 / ti), rel=1e-5)
    assert float(c1.sets["pid.ki"]) == pytest.approx(kc / ti, rel=1e-5)
    assert float(c1.sets["pid.kd"]) == pytest.approx(kc * 2.99, rel=1e-5)
    assert c1.sets["pid.deriv"] == "on_measurement" and c1.sets["pid.b"] == "0.5"
    assert float(c2.sets["pid.kp"]) < float(c1.sets["pid.kp"])
    assert ff.sets == {**c2.sets, "control.feedforward": "true"}
    keys = [c.key for c in so.controllers(FakeModel())]
    assert tuple(keys) == so.CONTROLLER_KEYS


def test_generated_scenarios(tmp_path: Path) -> None:
    ctrl = so.other_controllers()[2]
    spec = next(s for s in so.SCENARIOS if s.name == "step_5_15")
    text = so.scenario_text(spec, "linear", ctrl)
    data = tomllib.loads(text)
    assert data["plant"]["set"]["linear.num"] == so.LINEAR_NUM
    assert data["controller"]["set"] == {"time.lockstep_timeout": 10.0, "fuzzy.rule_base": "improved"}
    # At rest on the linear plant at 5 cm: Qp = Qop + (5 - 9) den0 / num.
    assert data["plant"]["qp_init_cm3s"] == pytest.approx(95.64 - 4 * 0.65295 / 0.1251, abs=1e-3)
    delay = next(s for s in so.SCENARIOS if s.name == "delay")
    noise = next(s for s in so.SCENARIOS if s.name == "noise")
    d = tomllib.loads(so.scenario_text(delay, "nonlinear", so.paper_pid()))
    assert d["plant"]["set"]["level2.delay"] == 0.3 and d["plant"]["set"]["level2.noise_std"] == 0.0
    n = tomllib.loads(so.scenario_text(noise, "nonlinear", so.paper_pid()))
    assert "set" not in n["plant"]  # the plant's default sensors
    # Nonlinear rig at rest at 9 cm (docs/paper.md section 2).
    assert d["plant"]["h1_init_cm"] == pytest.approx(13.601, abs=1e-3)
    assert d["plant"]["qp_init_cm3s"] == pytest.approx(95.64, abs=1e-2)
    p = tmp_path / "x.toml"
    p.write_text(so.scenario_text(delay, "nonlinear", so.paper_pid()))
    sc = parse(tomllib.loads(p.read_text()), p)
    assert sc.plant_set["level2.delay"] == "0.3" and [e.t for e in sc.timeline] == [5.0]


def test_selection_errors() -> None:
    with pytest.raises(ValueError, match="scenario nope: not known; allowed: step_9_10"):
        so.select(["nope"], [s.name for s in so.SCENARIOS], "scenario")


def test_shootout_slice_in_sil(tmp_path: Path, build_dir: Path) -> None:
    """The CI slice through tank-sil: the same frames and, bit for bit, the lockstep HIL telemetry
    (tests/python/sil), so the bus adds nothing this test could see; the bus path has its own tests."""
    out = tmp_path / "shoot"
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "shootout",
            "--slice",
            "--sil",
            "--out",
            str(out),
            "--build-dir",
            str(build_dir),
        ],
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    doc = json.loads((out / "shootout.json").read_text())
    res = doc["tables"]["nonlinear"]["step_9_10"]
    assert set(res) == set(so.CONTROLLER_KEYS)
    assert all(v["measured"] for v in res.values())
    # The paper's PID kicks its derivative into the pump limit on a setpoint step; the SIMC 2DOF PIDs do not.
    assert res["paper_pid"]["overshoot_pct"] > 10.0 and res["paper_pid"]["sat_s"] > 0.0
    assert res["simc_2"]["overshoot_pct"] < res["paper_pid"]["overshoot_pct"]
    assert doc["sentences"]["nonlinear"]["step_9_10"].startswith("step 9 -> 10 cm: ")
    assert (out / "shootout_nonlinear_step_9_10.png").stat().st_size > 10000
    assert "| step 9 -> 10 cm | paper PID |" in (out / "shootout.md").read_text()
