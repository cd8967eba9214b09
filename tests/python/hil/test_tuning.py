"""hil tune: each rule on a worked example (source and numbers stated), the form conversions, the half rule and the
reduction of a real linearisation, and the controller configuration it writes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hiltools import identify, loop, tuning
from hiltools.identify import Model

REPO = Path(__file__).resolve().parents[3]
PLANT = REPO / "build" / "bin" / "tank-plant"
needs_build = pytest.mark.skipif(not PLANT.is_file(), reason="needs build/bin/tank-plant (cmake --build build)")

# Skogestad (2003), "Simple analytic rules for model reduction and PID controller tuning", J. Process Control 13,
# section 3: g0(s) = (-0.3s+1)(0.08s+1) / ((2s+1)(s+1)(0.4s+1)(0.2s+1)(0.05s+1)^3). The inverse-response zero adds
# its 0.3 s to the dead time, the zero 0.08 against the lag 0.2 leaves 0.12 s of dead time; the half rule then
# gives FOPDT tau1 = 2.5, theta = 1.47 and SOPDT tau1 = 2, tau2 = 1.2, theta = 0.77 (k = 1).
SKOGESTAD_LAGS = [2.0, 1.0, 0.4, 0.05, 0.05, 0.05]
SKOGESTAD_DELAY = 0.3 + 0.12


def test_half_rule_on_skogestads_example() -> None:
    fo = tuning.half_rule(SKOGESTAD_LAGS, SKOGESTAD_DELAY, 1.0, 1)
    assert (fo.kind, fo.tau1_s, fo.dead_time_s) == ("fopdt", pytest.approx(2.5), pytest.approx(1.47))
    so = tuning.half_rule(SKOGESTAD_LAGS, SKOGESTAD_DELAY, 1.0, 2)
    assert (so.tau1_s, so.tau2_s, so.dead_time_s) == (pytest.approx(2.0), pytest.approx(1.2), pytest.approx(0.77))


def test_simc_on_skogestads_example() -> None:
    # SIMC with tau_c = theta: PI Kc = 2.5 / (1.47 + 1.47) = 0.850, tau_I = min(2.5, 4 * 2.94) = 2.5;
    # PID (series) Kc = 2 / (0.77 + 0.77) = 1.30, tau_I = min(2, 6.16) = 2, tau_D = 1.2.
    pi = tuning.simc(Model("fopdt", 1.0, 2.5, 0.0, 1.47))
    assert (pi.type, pi.kc, pi.ti_s, pi.td_s) == ("pi", pytest.approx(0.8503, abs=1e-4), 2.5, 0.0)
    pid = tuning.simc(Model("sopdt", 1.0, 2.0, 1.2, 0.77))
    assert (pid.form, pid.kc, pid.ti_s, pid.td_s) == ("series", pytest.approx(1.2987, abs=1e-4), 2.0, 1.2)
    # Series -> parallel: Kp = Kc (1 + Td/Ti) = 2.078, Ki = Kc/Ti = 0.649, Kd = Kc Td = 1.558.
    kp, ki, kd = pid.parallel
    assert (kp, ki, kd) == (
        pytest.approx(2.0779, abs=1e-4),
        pytest.approx(0.6494, abs=1e-4),
        pytest.approx(1.5584, abs=1e-4),
    )
    # A slow tau_c lets tau_I = 4 (tau_c + theta) take over only when that is below tau1.
    slow = tuning.simc(Model("fopdt", 2.0, 100.0, 0.0, 1.0), tau_c=4.0)
    assert slow.ti_s == pytest.approx(20.0)
    assert slow.kc == pytest.approx(100.0 / (2.0 * 5.0))


def test_series_and_parallel_forms_are_the_same_controller() -> None:
    kc, ti, td = 1.3, 2.0, 1.2
    kp, ki, kd = tuning.to_parallel(kc, ti, td, "series")
    s = 1j * np.array([0.01, 0.3, 0.7, 5.0])
    series = kc * (1 + 1 / (ti * s)) * (1 + td * s)
    np.testing.assert_allclose(kp + ki / s + kd * s, series, rtol=1e-12)
    kc2, ti2, td2 = tuning.series_to_ideal(kc, ti, td)
    np.testing.assert_allclose(kc2 * (1 + 1 / (ti2 * s) + td2 * s), series, rtol=1e-12)
    assert tuning.parallel_to_ideal(kp, ki, kd) == pytest.approx((kc2, ti2, td2))
    assert tuning.to_parallel(2.0, math.inf, 0.0, "ideal") == (2.0, 0.0, 0.0)


def test_ziegler_nichols_on_the_papers_ultimate_point() -> None:
    # The paper (docs/paper.md section 6): Ku = 142, Tu = 11.5 s; the classic rule gives Kp = 0.6 Ku = 85.2
    # (the paper used Ku/1.7 = 83.5), Ti = Tu/2 = 5.75 s, Td = Tu/8 = 1.4375 s, so Ki = 14.82 and Kd = 122.5.
    t = tuning.ziegler_nichols(142.0, 11.5)
    assert (t.kc, t.ti_s, t.td_s) == (pytest.approx(85.2), pytest.approx(5.75), pytest.approx(1.4375))
    kp, ki, kd = t.parallel
    assert (ki, kd) == (pytest.approx(14.817, abs=1e-3), pytest.approx(122.475, abs=1e-3))
    pi = tuning.ziegler_nichols(142.0, 11.5, "pi")
    assert (pi.kc, pi.ti_s) == (pytest.approx(63.9), pytest.approx(9.5833, abs=1e-4))


def test_tyreus_luyben() -> None:
    # Tyreus & Luyben (1992) / Luyben & Luyben, Essentials of Process Control (1997), Table of ultimate-gain rules:
    # PI Kc = Ku/3.2, tau_I = 2.2 Pu; PID Kc = Ku/2.2, tau_I = 2.2 Pu, tau_D = Pu/6.3. On the paper's Ku = 142,
    # Pu = 11.5 s: PI 44.375, 25.3 s; PID 64.545, 25.3 s, 1.8254 s.
    pi = tuning.tyreus_luyben(142.0, 11.5, "pi")
    assert (pi.kc, pi.ti_s) == (pytest.approx(44.375), pytest.approx(25.3))
    pid = tuning.tyreus_luyben(142.0, 11.5)
    assert (pid.kc, pid.ti_s, pid.td_s) == (
        pytest.approx(64.545, abs=1e-3),
        pytest.approx(25.3),
        pytest.approx(1.8254, abs=1e-4),
    )


def test_cohen_coon() -> None:
    # Cohen & Coon (1953) as tabulated in Seborg, Edgar & Mellichamp, Process Dynamics and Control: K = 1, tau = 10,
    # theta = 2 (r = 0.2), worked by hand: PI Kc = 5 (0.9 + 0.2/12) = 4.5833, Ti = 2 (30.6)/13 = 4.7077;
    # PID Kc = 5 (4/3 + 0.05) = 6.9167, Ti = 2 (33.2)/14.6 = 4.5479, Td = 8/11.4 = 0.70175.
    m = Model("fopdt", 1.0, 10.0, 0.0, 2.0)
    pi = tuning.cohen_coon(m, "pi")
    assert (pi.kc, pi.ti_s) == (pytest.approx(4.5833, abs=1e-4), pytest.approx(4.7077, abs=1e-4))
    pid = tuning.cohen_coon(m)
    assert (pid.kc, pid.ti_s, pid.td_s) == (
        pytest.approx(6.9167, abs=1e-4),
        pytest.approx(4.5479, abs=1e-4),
        pytest.approx(0.70175, abs=1e-5),
    )
    with pytest.raises(tuning.TuningError, match="dead time"):
        tuning.cohen_coon(Model("fopdt", 1.0, 10.0, 0.0, 0.0))


def test_imc_and_lambda() -> None:
    # Rivera, Morari & Skogestad (1986), Table 1, FOPDT with the first-order Pade: K = 1, tau = 10, theta = 2,
    # lambda = 2: Kc = 22/6 = 3.6667, Ti = 11, Td = 20/22 = 0.90909 (ideal form).
    t = tuning.imc(Model("fopdt", 1.0, 10.0, 0.0, 2.0), 2.0)
    assert (t.kc, t.ti_s, t.td_s) == (
        pytest.approx(3.6667, abs=1e-4),
        pytest.approx(11.0),
        pytest.approx(0.90909, abs=1e-5),
    )
    # SOPDT: Kc = (tau1 + tau2)/(K (lambda + theta)), Ti = tau1 + tau2, Td = tau1 tau2/(tau1 + tau2).
    s = tuning.imc(Model("sopdt", 0.5, 8.0, 2.0, 1.0), 1.0)
    assert (s.kc, s.ti_s, s.td_s) == (pytest.approx(10.0), pytest.approx(10.0), pytest.approx(1.6))
    # Lambda PI: Kc = tau / (K (lambda + theta)), Ti = tau; default lambda = tau.
    lam = tuning.lambda_tuning(Model("fopdt", 1.0, 10.0, 0.0, 2.0))
    assert (lam.kc, lam.ti_s, lam.params["lambda_s"]) == (pytest.approx(10.0 / 12.0), 10.0, 10.0)


def test_ultimate_point_of_a_fopdt() -> None:
    # K = 1, tau = theta = 1: the phase atan(w) + w = pi at w = 2.0288; Ku = sqrt(1 + w^2) = 2.2618, Tu = 3.0970 s.
    ku, tu = tuning.ultimate_point(Model("fopdt", 1.0, 1.0, 0.0, 1.0).frequency_response)
    assert (ku, tu) == (pytest.approx(2.2618, abs=1e-4), pytest.approx(3.0970, abs=1e-4))
    t = tuning.tune(Model("fopdt", 1.0, 1.0, 0.0, 1.0), "zn")
    assert t.kc == pytest.approx(0.6 * ku)
    with pytest.raises(tuning.TuningError, match="never reaches -180"):
        tuning.ultimate_point(Model("fopdt", 1.0, 1.0, 0.0, 0.0).frequency_response)
    with pytest.raises(tuning.TuningError, match="both"):
        tuning.tune(Model("fopdt", 1.0, 1.0, 0.0, 1.0), "zn", ku=3.0)


@needs_build
def test_linearisation_reduced_by_the_half_rule(tmp_path: Path) -> None:
    lin = loop.linearize(9.0)
    path = tmp_path / "lin.json"
    path.write_text(json.dumps(lin))
    so, _ = tuning.load_model(path)
    # Lags 14.844, 2.785 and the 1 s pump, no sensor delay, h/2 = 5 ms of hold.
    assert (so.kind, so.tau1_s, so.tau2_s, so.dead_time_s) == (
        "sopdt",
        pytest.approx(14.844, abs=1e-3),
        pytest.approx(2.785 + 0.5, abs=1e-3),
        pytest.approx(0.505, abs=1e-6),
    )
    fo, _ = tuning.load_model(path, 1)
    assert (fo.tau1_s, fo.dead_time_s) == (
        pytest.approx(14.844 + 2.785 / 2, abs=1e-3),
        pytest.approx(0.005 + 2.785 / 2 + 1, abs=1e-3),
    )
    assert fo.gain_cm_per_cm3s == pytest.approx(0.18821, abs=1e-5)
    # Continuous ultimate point of the full linearisation (docs/paper.md section 4: Ku = 135.9, Tu = 9.36 s).
    tf = lin["tf"]["q_cmd->h2"]

    def cont(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        return np.asarray(np.polyval(tf["num"], s) / np.polyval(tf["den"], s))

    ku, tu = tuning.ultimate_point(cont)
    assert (ku, tu) == (pytest.approx(135.9, abs=0.1), pytest.approx(9.36, abs=0.01))


def test_config_written_and_read_back(tmp_path: Path) -> None:
    t = tuning.simc(Model("sopdt", 0.19, 14.8, 3.3, 0.5))
    keys = tuning.controller_keys(t, b=0.5, c=0.0, deriv="on_measurement")
    ini = tmp_path / "c.ini"
    tuning.write_config(ini, keys, ["a comment"])
    back = tuning.read_config(ini)
    assert back == keys
    kp, ki, kd = t.parallel
    assert float(back["pid.kp"]) == pytest.approx(kp, rel=1e-5)
    assert float(back["pid.kd"]) == pytest.approx(kd, rel=1e-5)
    assert '"pid.deriv" = "on_measurement"' in tuning.toml_set_line(keys)
    with pytest.raises(tuning.TuningError, match="setpoint weights"):
        tuning.controller_keys(t, b=1.5)


def test_model_file_from_identify(tmp_path: Path) -> None:
    m = Model("fopdt", 0.2, 16.0, 0.0, 2.0, note="x")
    identify.save(m, tmp_path / "m.toml")
    back, lin = tuning.load_model(tmp_path / "m.toml")
    assert lin is None and back.tau1_s == 16.0
    with pytest.raises(tuning.TuningError, match="second time constant"):
        tuning.load_model(tmp_path / "m.toml", 2)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(tuning.TuningError, match="kind"):
        tuning.load_model(tmp_path / "bad.json")
