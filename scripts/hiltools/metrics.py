"""Step and disturbance response metrics (formulas and their sources: docs/metrics.md).

Rise time, settling time and overshoot follow MATLAB's ``stepinfo(y, t, yfinal, yinit)``: every threshold is a
fraction of the step size ``yfinal - yinit``, measured from the level before the step (``yinit``), so a step from
9 cm to 10 cm has a 2 % settling band of +-0.02 cm, not +-0.2 cm. Times are seconds after the step, crossings are
linearly interpolated between samples, and negative steps are handled by normalising the response to
``z = (y - yinit) / (yfinal - yinit)``.

All functions take plain NumPy arrays: ``t`` in s (strictly increasing), levels in cm, flows in cm^3/s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

# MATLAB stepinfo defaults.
SETTLING_THRESHOLD = 0.02
RISE_TIME_LIMITS = (0.1, 0.9)
# A disturbance is recovered when the level is back within this band around the setpoint, cm.
RECOVERY_BAND_CM = 0.05


@dataclass
class StepInfo:
    """Characteristics of one step response; times in s after the step, None when not reached in the window."""

    yinit: float
    yfinal: float
    overshoot_pct: float
    undershoot_pct: float
    rise_time_s: float | None
    settling_time_s: float | None
    peak: float
    peak_time_s: float


@dataclass
class IntegralMetrics:
    """Error integrals of e = r - y over a window, and the control effort of u (cm^3/s) in it."""

    iae: float  # integral |e| dt, cm*s
    ise: float  # integral e^2 dt, cm^2*s
    itae: float  # integral (t - t0)|e| dt, cm*s^2
    control_effort_cm3: float  # integral |u - u_final| dt, cm^3
    control_tv_cm3s: float  # total variation sum |u[k] - u[k-1]|, cm^3/s


@dataclass
class DisturbanceInfo:
    """Response to a load change applied at t_start (s); deviation d = y - reference, cm."""

    t_start: float
    reference_cm: float
    peak_deviation_cm: float  # signed value of d where |d| is largest
    peak_time_s: float  # after t_start
    recovery_time_s: float | None  # after t_start; None when not back within the band by the window's end
    recovery_band_cm: float
    recovered: bool
    iae: float  # integral |d| dt over the window, cm*s


def _check_trace(t: np.ndarray, y: np.ndarray) -> None:
    if t.ndim != 1 or t.shape != y.shape:
        raise ValueError(f"t and y must be 1-D arrays of the same length (got {t.shape} and {y.shape})")
    if t.size < 2:
        raise ValueError("a trace needs at least 2 samples")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float | None:
    """Time at which z first reaches level (rising), interpolated between the samples around it."""
    above = np.nonzero(z >= level)[0]
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(t[0])
    z0, z1 = z[i - 1], z[i]
    frac = (level - z0) / (z1 - z0)
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _entry_time(t: np.ndarray, dev: np.ndarray, band: float) -> float | None:
    """Time after which |dev| stays <= band until the end: the last entry into the band, interpolated.

    t[0] when dev never leaves the band, None when the last sample is still outside.
    """
    outside = np.nonzero(np.abs(dev) > band)[0]
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == t.size - 1:
        return None
    a0, a1 = abs(dev[i]), abs(dev[i + 1])
    frac = (a0 - band) / (a0 - a1) if a0 != a1 else 1.0
    return float(t[i] + frac * (t[i + 1] - t[i]))


def step_info(
    t: np.ndarray,
    y: np.ndarray,
    yinit: float,
    yfinal: float,
    settling_threshold: float = SETTLING_THRESHOLD,
    rise_time_limits: tuple[float, float] = RISE_TIME_LIMITS,
) -> StepInfo:
    """MATLAB-stepinfo characteristics of the response y(t) to a step applied at t[0].

    yinit is the level before the step, yfinal the steady-state value of the response (not the setpoint: the
    difference between the two is the steady-state error). Raises ValueError on a zero-size step.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    _check_trace(t, y)
    size = yfinal - yinit
    if size == 0.0 or not math.isfinite(size):
        raise ValueError(f"step size yfinal - yinit must be finite and non-zero (got {size})")
    lo, hi = rise_time_limits
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"rise_time_limits must satisfy 0 <= low < high <= 1 (got {rise_time_limits})")
    if not 0.0 < settling_threshold < 1.0:
        raise ValueError(f"settling_threshold must be in (0, 1) (got {settling_threshold})")
    tr = t - t[0]
    z = (y - yinit) / size
    t_lo = _first_crossing(tr, z, lo)
    t_hi = _first_crossing(tr, z, hi)
    rise = t_hi - t_lo if t_lo is not None and t_hi is not None else None
    settling = _entry_time(tr, y - yfinal, settling_threshold * abs(size))
    k_peak = int(np.argmax(z))
    return StepInfo(
        yinit=float(yinit),
        yfinal=float(yfinal),
        overshoot_pct=100.0 * max(0.0, float(np.max(z)) - 1.0),
        undershoot_pct=100.0 * max(0.0, -float(np.min(z))),
        rise_time_s=rise,
        settling_time_s=settling,
        peak=float(y[k_peak]),
        peak_time_s=float(tr[k_peak]),
    )


def integral_metrics(t: np.ndarray, r: np.ndarray, y: np.ndarray, u: np.ndarray, u_final: float) -> IntegralMetrics:
    """IAE, ISE, ITAE of e = r - y and the control effort of u over the window t (trapezoidal rule).

    Samples where y or u is NaN (no valid level yet) are left out.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    r = np.asarray(r, dtype=float)
    u = np.asarray(u, dtype=float)
    _check_trace(t, y)
    keep = np.isfinite(y) & np.isfinite(r) & np.isfinite(u)
    t, y, r, u = t[keep], y[keep], r[keep], u[keep]
    if t.size < 2:
        nan = float("nan")
        return IntegralMetrics(nan, nan, nan, nan, nan)
    e = r - y
    tr = t - t[0]
    return IntegralMetrics(
        iae=float(np.trapezoid(np.abs(e), t)),
        ise=float(np.trapezoid(e * e, t)),
        itae=float(np.trapezoid(tr * np.abs(e), t)),
        control_effort_cm3=float(np.trapezoid(np.abs(u - u_final), t)),
        control_tv_cm3s=float(np.sum(np.abs(np.diff(u)))),
    )


def disturbance_info(t: np.ndarray, y: np.ndarray, reference: float, band: float = RECOVERY_BAND_CM) -> DisturbanceInfo:
    """Peak deviation and recovery time of y from reference after a load change at t[0].

    Recovery time: from t[0] until |y - reference| <= band for the rest of the window (0 when it never left).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    _check_trace(t, y)
    if not band > 0.0:
        raise ValueError(f"recovery band must be > 0 cm (got {band})")
    keep = np.isfinite(y)
    t, y = t[keep], y[keep]
    if t.size < 2:
        raise ValueError("a disturbance window needs at least 2 valid samples")
    tr = t - t[0]
    dev = y - reference
    k = int(np.argmax(np.abs(dev)))
    recovery = _entry_time(tr, dev, band)
    return DisturbanceInfo(
        t_start=float(t[0]),
        reference_cm=float(reference),
        peak_deviation_cm=float(dev[k]),
        peak_time_s=float(tr[k]),
        recovery_time_s=recovery,
        recovery_band_cm=float(band),
        recovered=recovery is not None,
        iae=float(np.trapezoid(np.abs(dev), t)),
    )


def window_mean(t: np.ndarray, y: np.ndarray, t_from: float, t_to: float) -> float:
    """Mean of the finite samples of y with t_from <= t < t_to; NaN when there are none."""
    sel = (t >= t_from) & (t < t_to) & np.isfinite(y)
    if not np.any(sel):
        return float("nan")
    return float(np.mean(y[sel]))


def as_dict(obj: Any) -> dict[str, Any]:
    """A metrics dataclass as a JSON-ready dict (NaN becomes None)."""
    out = {}
    for key, value in asdict(obj).items():
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        out[key] = value
    return out
