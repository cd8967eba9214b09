"""hil loop: margins and Ms against closed forms, the sampled plant and the discrete PID against their time-domain
definitions, the stability verdict against the gain margin, and the rig's figures (docs/tuning.md)."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize  # type: ignore[import-untyped]
import scipy.signal  # type: ignore[import-untyped]

from hiltools import loop

REPO = Path(__file__).resolve().parents[3]
BIN = REPO / "build" / "bin"
needs_build = pytest.mark.skipif(
    not (BIN / "tank-plant").is_file() or not (BIN / "tank-controller").is_file(), reason="needs build/bin"
)
W = np.logspace(-4, 3, 6000)


def test_p_control_of_a_first_order_plant() -> None:
    # L = a/(tau s + 1): |L| = 1 at wc = sqrt(a^2 - 1)/tau, PM = 180 - atan(sqrt(a^2 - 1)) degrees, no phase
    # crossover (GM infinite), |S| rises monotonically towards 1 (Ms = 1), |S| = 1/sqrt(2) at
    # w = sqrt((1 + a)^2 - 2)/tau.
    a, tau = 4.0, 2.0
    m = loop.margins(lambda w: a / (tau * 1j * w + 1), W)
    assert m.wc_rad_s == pytest.approx(math.sqrt(a * a - 1) / tau, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(180 - math.degrees(math.atan(math.sqrt(a * a - 1))), rel=1e-9)
    assert math.isinf(m.gain_margin)
    assert m.ms == pytest.approx(1.0, abs=1e-5)
    assert m.bandwidth_rad_s == pytest.approx(math.sqrt((1 + a) ** 2 - 2) / tau, rel=1e-9)


def test_integrator_with_delay() -> None:
    # L = k e^(-theta s)/s: wc = k, PM = 90 deg - theta k, phase -180 at w = pi/(2 theta), GM = pi/(2 theta k),
    # delay margin = (pi/2 - theta k)/k.
    k, theta = 0.5, 1.0
    m = loop.margins(lambda w: k * np.exp(-theta * 1j * w) / (1j * w), W)
    assert m.wc_rad_s == pytest.approx(k, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(theta * k), rel=1e-9)
    assert m.gain_margin == pytest.approx(math.pi / (2 * theta * k), rel=1e-9)
    assert m.w180_rad_s == pytest.approx(math.pi / (2 * theta), rel=1e-9)
    assert m.delay_margin_s == pytest.approx((math.pi / 2 - theta * k) / k, rel=1e-9)


@pytest.mark.parametrize("zeta", [0.2, 0.4, 0.6])
def test_standard_second_order_loop(zeta: float) -> None:
    # L = wn^2/(s (s + 2 zeta wn)): PM = atan(2 zeta / sqrt(sqrt(1 + 4 zeta^4) - 2 zeta^2)),
    # Mt = 1/(2 zeta sqrt(1 - zeta^2)); Ms is the maximum of the closed form
    # |S|^2 = x (x + 4 zeta^2) / ((1 - x)^2 + 4 zeta^2 x), x = (w/wn)^2, found here by a separate 1-D search.
    wn = 0.7
    m = loop.margins(lambda w: wn**2 / (1j * w * (1j * w + 2 * zeta * wn)), W)
    pm = math.degrees(math.atan(2 * zeta / math.sqrt(math.sqrt(1 + 4 * zeta**4) - 2 * zeta**2)))
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-8)
    assert m.mt == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=1e-4)

    def s2(x: float) -> float:
        return x * (x + 4 * zeta**2) / ((1 - x) ** 2 + 4 * zeta**2 * x)

    best = scipy.optimize.minimize_scalar(
        lambda x: -s2(x), bounds=(0.01, 100), method="bounded", options={"xatol": 1e-12}
    )
    assert m.ms == pytest.approx(math.sqrt(-best.fun), rel=1e-8)
    assert m.w_ms_rad_s == pytest.approx(wn * math.sqrt(best.x), rel=1e-4)


def test_sampled_plant_is_exact_at_the_samples() -> None:
    # ZOH of K e^(-theta s)/(tau s + 1) with theta = 2.37 periods: its step response at the samples is the
    # continuous one, K (1 - exp(-(t - theta)/tau)).
    h, k, tau, theta = 0.1, 0.2, 3.0, 0.237
    p = loop.discrete_plant([k], [tau, 1.0], theta, h)
    num, den = p.polynomials()
    n = 200
    y = scipy.signal.lfilter(np.concatenate((np.zeros(den.size - num.size), num)), den, np.ones(n))
    t = h * np.arange(n)
    np.testing.assert_allclose(y, k * (1 - np.exp(-np.clip(t - theta, 0, None) / tau)), atol=1e-12)
    assert abs(p.response(np.array([1e-9]))[0]) == pytest.approx(k, rel=1e-6)


def test_discrete_pid_is_the_c_implementation() -> None:
    # pid.h: I(k) = I(k-1) + Ki h e(k); d(k) = Tf/(Tf + h) d(k-1) + (w(k) - w(k-1))/(Tf + h); u = Kp e + I + Kd d,
    # from rest, with e = w = -y (the feedback path).
    c = loop.Pid("x", 83.5, 14.5, 120.0, 0.1437, 0.01)
    rng = np.random.default_rng(3)
    e = rng.normal(size=300)
    integ, d, w_prev = 0.0, 0.0, 0.0
    u = np.zeros(e.size)
    for k, ek in enumerate(e):
        integ += c.ki * c.h_s * ek
        d = c.tf_s / (c.tf_s + c.h_s) * d + (ek - w_prev) / (c.tf_s + c.h_s)
        w_prev = ek
        u[k] = c.kp * ek + integ + c.kd * d
    num, den = loop.pid_polynomials(c)
    np.testing.assert_allclose(scipy.signal.lfilter(num, den, e), u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        loop.pid_response(c, np.array([0.3])), np.polyval(num, np.exp(0.003j)) / np.polyval(den, np.exp(0.003j))
    )


def test_stability_verdict_agrees_with_the_gain_margin() -> None:
    h = 0.01
    plant = loop.discrete_plant([0.0045527], [1.0, 1.42644, 0.45063, 0.0241897], 0.3, h)
    base = loop.Pid("pi", 20.0, 1.2, 0.0, 0.0, h)
    m = loop.analyse(base, plant)
    assert m.stable and m.gain_margin > 1.5
    for factor, stable in ((0.98, True), (1.02, False)):
        g = factor * m.gain_margin
        scaled = loop.Pid("pi", g * base.kp, g * base.ki, 0.0, 0.0, h)
        assert loop.closed_loop_stable(scaled, plant) is stable


@needs_build
def test_the_papers_pid_on_the_rig() -> None:
    # docs/controller.md: the Table II PID on the linearised rig at H2 = 9 cm crosses over at 0.57 rad/s with a
    # phase margin of 35 degrees.
    lin = loop.linearize(9.0)
    tf = lin["tf"]["q_cmd->h2"]
    c = loop.pid_from_keys("paper", {})
    assert (c.kp, c.ki, c.kd, c.h_s) == (83.5, 14.5, 120.0, 0.01)
    m = loop.analyse(c, loop.discrete_plant(tf["num"], tf["den"], 0.0, c.h_s))
    assert m.stable
    assert m.wc_rad_s == pytest.approx(0.57, abs=0.01)
    assert m.phase_margin_deg == pytest.approx(35, abs=1)
    # A 0.3 s sensor delay costs wc * 0.3 s = 10 degrees.
    m3 = loop.analyse(c, loop.discrete_plant(tf["num"], tf["den"], 0.3, c.h_s))
    assert m.phase_margin_deg - m3.phase_margin_deg == pytest.approx(math.degrees(0.3 * m.wc_rad_s), abs=1.0)


@needs_build
def test_fuzzy_gain_box() -> None:
    g = loop.fuzzy_gains({})
    # docs/fuzzy_pid.md: at rest Kp = 84; reachable Kp 36.96 .. 131.04, Ki 2.772 .. 9.828.
    assert g["rest"][0] == pytest.approx(84.0, abs=1e-6)
    assert (g["min"][0], g["max"][0]) == (pytest.approx(36.96, abs=1e-3), pytest.approx(131.04, abs=1e-3))
    assert (g["min"][1], g["max"][1]) == (pytest.approx(2.772, abs=1e-3), pytest.approx(9.828, abs=1e-3))
    pids, _ = loop.fuzzy_pids({})
    assert len(pids) == 9 and all(p.tf_s == loop.fuzzy_deriv_filter_s() for p in pids)


@needs_build
def test_cli(tmp_path: Path) -> None:
    ini = tmp_path / "simc.ini"
    lin = tmp_path / "lin.json"
    lin.write_text(
        subprocess.run(
            [str(BIN / "tank-plant"), "linearize", "--h2", "9", "--json"], check=True, capture_output=True, text=True
        ).stdout
    )
    hil = [str(REPO / ".venv" / "bin" / "python"), "-m", "hiltools"]
    subprocess.run(
        hil + ["tune", "--model", str(lin), "--rule", "simc", "--out", str(ini)], check=True, capture_output=True
    )
    r = subprocess.run(
        hil + ["loop", "--controller", "pid", "--controller", str(ini), "--h2", "9", "--json", "--plot", str(tmp_path)],
        check=True,
        capture_output=True,
        text=True,
    )
    out = json.loads(r.stdout)
    assert [x["controller"]["name"] for x in out["loops"]] == ["pid (Table II)", "simc"]
    assert all(x["margins"]["stable"] for x in out["loops"])
    assert (tmp_path / "bode.png").is_file() and (tmp_path / "nyquist.png").is_file()
    bad = subprocess.run(hil + ["loop", "--controller", "pid", "--h2", "25"], capture_output=True, text=True)
    assert bad.returncode == 2 and "model.rim1 = 30 cm" in bad.stderr
