"""Synthetic LCM logs with known step and disturbance responses, written with lcm.EventLog."""

from __future__ import annotations

import math
from pathlib import Path

import lcm

from hiltools import lcmtypes

PERIOD_S = 0.01
T_STEP = 5.0
TAU = 2.0
T_DIST = 40.0
DIST_PEAK = -0.4
DIST_T_PEAK = 3.0
T_END = 80.0


def h2_at(t: float) -> float:
    """9 cm, first-order step to 10 cm at T_STEP, a dip of DIST_PEAK cm peaking DIST_T_PEAK s after T_DIST."""
    y = 9.0
    if t >= T_STEP:
        y += 1.0 - math.exp(-(t - T_STEP) / TAU)
    if t >= T_DIST:
        s = (t - T_DIST) / DIST_T_PEAK
        y += DIST_PEAK * s * math.exp(1.0 - s)
    return y


def write_log(path: Path, with_truth: bool = True, noise: float = 0.0, safe_at: float | None = None) -> None:
    """A log of T_END s of controller periods (and, with_truth, plant truth with qd2 = -20 from T_DIST)."""
    types = lcmtypes.load_types()
    log = lcm.EventLog(str(path), "w", overwrite=True)
    n = int(round(T_END / PERIOD_S))
    wall0 = 1_700_000_000_000_000
    for k in range(n):
        t = k * PERIOD_S
        utime = int(round(t * 1e6))
        h2 = h2_at(t)
        wobble = noise * math.sin(97.0 * t)
        if with_truth:
            tr = types.plant_truth_t()
            tr.utime = utime
            tr.sample = k
            tr.h1_cm = 1.511 * h2
            tr.h2_cm = h2
            tr.q_pump_cm3s = 95.64
            tr.q_cmd_cm3s = 95.64
            tr.qd2_cm3s = -20.0 if t >= T_DIST else 0.0
            tr.a1, tr.a2, tr.a3 = 14.3, 14.3, 20.0
            log.write_event(wall0 + utime, lcmtypes.CH_TRUTH, tr.encode())
        st = types.controller_status_t()
        st.utime = utime
        st.cycle = k
        st.wall_utime = utime
        st.setpoint_cm = 10.0 if t >= T_STEP else 9.0
        st.h1_cm = 1.511 * h2 + wobble
        st.h2_cm = h2 + wobble
        st.error_cm = st.setpoint_cm - st.h2_cm
        st.q_cmd_cm3s = 95.64 + 50.0 * math.exp(-(t - T_STEP) / TAU) if t >= T_STEP else 95.64
        st.q_pump_fb_cm3s = st.q_cmd_cm3s
        st.kp, st.ki, st.kd = 83.5, 14.5, 120.0
        safe = safe_at is not None and t >= safe_at
        st.state = 3 if safe else 2
        st.pump_enable = not safe
        st.fault_bits = 0x10 if safe else 0
        st.safe_cause = 0x10 if safe else 0
        log.write_event(wall0 + utime + 300, lcmtypes.CH_STATUS, st.encode())
    log.close()
