"""Each metric of scripts/hiltools/metrics.py on synthetic traces with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hiltools import metrics as mx

DT = 0.01


def first_order(tau: float, yinit: float, yfinal: float, t_end: float, dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, t_end, dt)
    return t, yinit + (yfinal - yinit) * (1.0 - np.exp(-t / tau))


def second_order(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    phi = math.acos(zeta)
    return 1.0 - np.exp(-zeta * wn * t) / math.sqrt(1.0 - zeta * zeta) * np.sin(wd * t + phi)


def reference_times(t: np.ndarray, z: np.ndarray, band: float) -> tuple[float, float]:
    """Rise 10-90 % and settling time by brute force on a very fine grid (no interpolation)."""
    t10 = t[np.argmax(z >= 0.1)]
    t90 = t[np.argmax(z >= 0.9)]
    outside = np.nonzero(np.abs(z - 1.0) > band)[0]
    return float(t90 - t10), float(t[outside[-1] + 1])


@pytest.mark.parametrize("tau", [0.5, 2.0, 7.445])
def test_first_order_unit_step(tau: float) -> None:
    t, y = first_order(tau, 0.0, 1.0, 20 * tau)
    si = mx.step_info(t, y, 0.0, 1.0)
    assert si.rise_time_s == pytest.approx(tau * math.log(9.0), abs=2e-4 * tau + 1e-4)
    assert si.settling_time_s == pytest.approx(tau * math.log(50.0), abs=2e-4 * tau + 1e-4)
    assert si.overshoot_pct == 0.0
    assert si.undershoot_pct == 0.0


def test_first_order_with_offset_measures_from_yinit() -> None:
    # 9 -> 10 cm: the band is 2 % of the 1 cm step (0.02 cm), not 2 % of 10 cm (python-control's choice).
    tau = 3.0
    t, y = first_order(tau, 9.0, 10.0, 60.0)
    si = mx.step_info(t, y, 9.0, 10.0)
    assert si.rise_time_s == pytest.approx(tau * math.log(9.0), abs=1e-3)
    assert si.settling_time_s == pytest.approx(tau * math.log(50.0), abs=1e-3)
    # Measured from 0 instead, 2 % of 10 cm would be reached when e^(-t/tau) = 0.2: a much shorter time.
    assert si.settling_time_s > tau * math.log(5.0) + 1.0


def test_negative_step() -> None:
    tau = 1.5
    t, y = first_order(tau, 14.0, 11.0, 30.0)
    si = mx.step_info(t, y, 14.0, 11.0)
    assert si.rise_time_s == pytest.approx(tau * math.log(9.0), abs=1e-3)
    assert si.settling_time_s == pytest.approx(tau * math.log(50.0), abs=1e-3)
    assert si.overshoot_pct == 0.0
    assert si.peak == pytest.approx(11.0, abs=1e-6)


@pytest.mark.parametrize("zeta", [0.2, 0.35, 0.5, 0.7])
def test_second_order_underdamped(zeta: float) -> None:
    wn = 0.8
    t_end = 12.0 / (zeta * wn)
    fine = np.arange(0.0, t_end, 1e-5)
    rise_ref, settle_ref = reference_times(fine, second_order(zeta, wn, fine), 0.02)
    t = np.arange(0.0, t_end, DT)
    yinit, size = 9.0, 5.0
    y = yinit + size * second_order(zeta, wn, t)
    si = mx.step_info(t, y, yinit, yinit + size)
    assert si.overshoot_pct == pytest.approx(100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta)), abs=0.01)
    assert si.rise_time_s == pytest.approx(rise_ref, abs=2e-3)
    assert si.settling_time_s == pytest.approx(settle_ref, abs=DT)
    assert si.peak_time_s == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta * zeta)), abs=DT)


def test_second_order_negative_step_overshoot_is_positive() -> None:
    zeta, wn = 0.4, 1.0
    t = np.arange(0.0, 40.0, DT)
    y = 12.0 - 2.0 * second_order(zeta, wn, t)
    si = mx.step_info(t, y, 12.0, 10.0)
    assert si.overshoot_pct == pytest.approx(100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta)), abs=0.01)
    assert si.peak < 10.0


def test_not_settled_and_not_risen() -> None:
    t, y = first_order(10.0, 0.0, 1.0, 5.0)  # window far too short
    si = mx.step_info(t, y, 0.0, 1.0)
    assert si.settling_time_s is None
    assert si.rise_time_s is None


def test_custom_thresholds() -> None:
    tau = 2.0
    t, y = first_order(tau, 0.0, 1.0, 40.0)
    si = mx.step_info(t, y, 0.0, 1.0, settling_threshold=0.05, rise_time_limits=(0.05, 0.95))
    assert si.settling_time_s == pytest.approx(tau * math.log(20.0), abs=1e-3)
    assert si.rise_time_s == pytest.approx(tau * math.log(0.95 / 0.05), abs=1e-3)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"yinit": 1.0, "yfinal": 1.0}, "non-zero"),
        ({"yinit": 0.0, "yfinal": 1.0, "settling_threshold": 0.0}, "settling_threshold"),
        ({"yinit": 0.0, "yfinal": 1.0, "rise_time_limits": (0.9, 0.1)}, "rise_time_limits"),
    ],
)
def test_step_info_rejects_bad_arguments(kwargs: dict, message: str) -> None:
    t, y = first_order(1.0, 0.0, 1.0, 10.0)
    with pytest.raises(ValueError, match=message):
        mx.step_info(t, y, **kwargs)


def test_non_increasing_time_is_rejected() -> None:
    with pytest.raises(ValueError, match="increasing"):
        mx.step_info(np.array([0.0, 1.0, 1.0]), np.array([0.0, 0.5, 1.0]), 0.0, 1.0)


def test_integral_metrics_exponential_error() -> None:
    # e(t) = exp(-t/tau): IAE = tau, ISE = tau/2, ITAE = tau^2 (over an infinite window).
    tau = 2.0
    t = np.arange(0.0, 40 * tau, 0.001)
    y = 1.0 - np.exp(-t / tau)
    r = np.ones_like(t)
    u = 5.0 + 3.0 * np.exp(-t / tau)
    im = mx.integral_metrics(t, r, y, u, u_final=5.0)
    assert im.iae == pytest.approx(tau, rel=1e-4)
    assert im.ise == pytest.approx(tau / 2.0, rel=1e-4)
    assert im.itae == pytest.approx(tau * tau, rel=1e-4)
    assert im.control_effort_cm3 == pytest.approx(3.0 * tau, rel=1e-4)
    assert im.control_tv_cm3s == pytest.approx(3.0, rel=1e-3)


def test_integral_metrics_skip_nan_samples() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    y = np.where(t < 1.0, np.nan, 0.5)
    im = mx.integral_metrics(t, np.ones_like(t), y, np.zeros_like(t), 0.0)
    assert im.iae == pytest.approx(0.5 * (t[-1] - 1.0), rel=1e-6)


def disturbance_trace(peak: float, t_peak: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """d(s) = peak (s/T) e^(1 - s/T): largest |d| = |peak| at s = T, then decays."""
    t = np.arange(0.0, t_end, DT)
    return t, 9.0 + peak * (t / t_peak) * np.exp(1.0 - t / t_peak)


def test_disturbance_peak_and_recovery() -> None:
    peak, tp = -0.6, 4.0
    t, y = disturbance_trace(peak, tp, 80.0)
    di = mx.disturbance_info(t, y, 9.0, band=0.05)
    assert di.peak_deviation_cm == pytest.approx(peak, abs=1e-6)
    assert di.peak_time_s == pytest.approx(tp, abs=DT)
    fine = np.arange(tp, 80.0, 1e-5)
    d = peak * (fine / tp) * np.exp(1.0 - fine / tp)
    expected = fine[np.nonzero(np.abs(d) > 0.05)[0][-1] + 1]
    assert di.recovered
    assert di.recovery_time_s == pytest.approx(expected, abs=1e-3)


def test_disturbance_not_recovered() -> None:
    t = np.arange(0.0, 30.0, DT)
    y = 9.0 - 0.3 * (1.0 - np.exp(-t / 3.0))  # settles at an offset: no integral action
    di = mx.disturbance_info(t, y, 9.0, band=0.05)
    assert not di.recovered
    assert di.recovery_time_s is None
    assert di.peak_deviation_cm == pytest.approx(-0.3, abs=1e-4)


def test_disturbance_that_never_leaves_the_band() -> None:
    t = np.arange(0.0, 10.0, DT)
    di = mx.disturbance_info(t, 9.0 + 0.01 * np.sin(t), 9.0, band=0.05)
    assert di.recovery_time_s == 0.0


def test_window_mean_and_as_dict() -> None:
    t = np.arange(0.0, 10.0, 1.0)
    assert mx.window_mean(t, t, 2.0, 5.0) == pytest.approx(3.0)
    assert math.isnan(mx.window_mean(t, t, 20.0, 30.0))
    d = mx.as_dict(mx.IntegralMetrics(float("nan"), 1.0, 2.0, 3.0, 4.0))
    assert d["iae"] is None and d["ise"] == 1.0
