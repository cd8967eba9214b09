"""From a telemetry table (and the scenario, when known) to metrics.json: steps, disturbances, states, levels.

Steps are found in the telemetry itself (changes of the setpoint in use), so a rig log without a scenario is
analysed the same way. Disturbance times come from the scenario's timeline, else from changes of the plant's
truth (qd1, qd2, a1, a2, a3); a rig log without either has none. Each step or disturbance is measured up to the
next step, disturbance, fault or runner action, or the end of the log. Definitions: docs/metrics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import dbc
from . import metrics as mx
from .lcmtypes import describe_faults
from .scenario import MetricsConfig, Scenario
from .telemetry import Telemetry

# Setpoint changes closer together than this are one step (a ramped or repeated command), s.
STEP_MERGE_S = 1.0
TRUTH_DISTURBANCE_COLUMNS = ("qd1", "qd2", "a1", "a2", "a3")


@dataclass(frozen=True)
class Boundary:
    t: float
    kind: str  # step, disturbance, fault, action
    label: str


def _changes(t: np.ndarray, x: np.ndarray, tol: float) -> list[int]:
    """Indices of the finite samples that differ by more than tol from the finite sample before them."""
    ok = np.nonzero(np.isfinite(x))[0]
    if ok.size < 2:
        return []
    xs = x[ok]
    return [int(i) for i in ok[1:][np.abs(np.diff(xs)) > tol]]


def find_steps(t: np.ndarray, sp: np.ndarray) -> list[tuple[int, float, float]]:
    """(index of the first changed sample, setpoint before, setpoint after) per step of the setpoint."""
    idx = _changes(t, sp, 1e-6)
    steps: list[tuple[int, float, float]] = []
    for i in idx:
        if steps and t[i] - t[steps[-1][0]] < STEP_MERGE_S:
            first, before, _ = steps[-1]
            steps[-1] = (first, before, float(sp[i]))
        else:
            prev = sp[:i][np.isfinite(sp[:i])]
            steps.append((i, float(prev[-1]), float(sp[i])))
    return [s for s in steps if abs(s[2] - s[1]) > 1e-6]


def disturbance_boundaries(tel: Telemetry, scenario: Scenario | None) -> list[Boundary]:
    if scenario is not None:
        out: dict[float, list[str]] = {}
        for e in scenario.timeline:
            if e.kind == "disturbance":
                out.setdefault(e.t, []).append(f"{e.key} = {e.value}")
        return [Boundary(t, "disturbance", ", ".join(v)) for t, v in sorted(out.items())]
    if not tel.has_truth:
        return []
    t = tel["t"]
    found: dict[int, list[str]] = {}
    for col in TRUTH_DISTURBANCE_COLUMNS:
        for i in _changes(t, tel[col], 1e-9):
            found.setdefault(i, []).append(f"{col} = {tel[col][i]:g}")
    return [Boundary(float(t[i]), "disturbance", ", ".join(v)) for i, v in sorted(found.items())]


def other_boundaries(scenario: Scenario | None) -> list[Boundary]:
    if scenario is None:
        return []
    out = []
    for e in scenario.timeline:
        if e.kind in ("fault", "action", "algorithm", "reset"):
            out.append(Boundary(e.t, e.kind, f"{e.key} = {e.value}"))
    return out


def _next_boundary(t0: float, bounds: list[Boundary], t_last: float) -> float:
    later = [b.t for b in bounds if b.t > t0 + 1e-9]
    return min(later) if later else t_last + 1e-9


def _num(x: float | None) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return float(x)


SIGNALS = ("auto", "truth", "measured")
SIGNAL_TEXT = {
    "truth": "true_h2: tank 2 level of the plant emulator (TANK_PLANT_TRUTH, no sensor noise), cm",
    "measured": "h2: tank 2 level as received by the controller (LEVEL2 frames, with the sensor's noise), cm",
}


def pick_signal(tel: Telemetry, signal: str) -> str:
    """'truth' when asked, or for 'auto' when the log has plant truth for most periods; else 'measured'."""
    if signal not in SIGNALS:
        raise ValueError(f"signal '{signal}' is not allowed; allowed: {', '.join(SIGNALS)}")
    if signal != "auto":
        if signal == "truth" and not tel.has_truth:
            raise ValueError("signal 'truth' asked for, but the log holds no TANK_PLANT_TRUTH (the real rig?)")
        return signal
    if tel.has_truth and np.count_nonzero(np.isfinite(tel["true_h2"])) >= 0.5 * len(tel):
        return "truth"
    return "measured"


def analyse(
    tel: Telemetry, scenario: Scenario | None, cfg: MetricsConfig | None = None, signal: str = "auto"
) -> dict[str, Any]:
    """The metrics.json object (docs/experiments.md)."""
    cfg = cfg or (scenario.metrics if scenario is not None else MetricsConfig())
    t = tel["t"]
    used = pick_signal(tel, signal)
    y = tel["true_h2"] if used == "truth" else tel["h2"]
    sp = tel["setpoint"]
    u = tel["q_cmd"]
    t_last = float(t[-1])
    steps_found = find_steps(t, sp)
    bounds = [Boundary(float(t[i]), "step", f"setpoint {a:g} -> {b:g} cm") for i, a, b in steps_found]
    dist = disturbance_boundaries(tel, scenario)
    bounds += dist + other_boundaries(scenario)
    fw = cfg.final_window_s

    steps: list[dict[str, Any]] = []
    for i, before, after in steps_found:
        t_step = float(t[i])
        t_end = _next_boundary(t_step, bounds, t_last)
        prev = max([b.t for b in bounds if b.t < t_step - 1e-9], default=float(t[0]))
        sel = (t >= t_step) & (t < t_end) & np.isfinite(y)
        entry: dict[str, Any] = {
            "t_step": t_step,
            "t_end": float(min(t_end, t_last)),
            "setpoint_from": before,
            "setpoint_to": after,
        }
        if np.count_nonzero(sel) < 3:
            entry["error"] = "fewer than 3 valid samples before the next event"
            steps.append(entry)
            continue
        yinit = mx.window_mean(t, y, max(prev, t_step - fw), t_step)
        if not math.isfinite(yinit):
            yinit = float(y[max(i - 1, 0)])
        t_final_from = max(t_step, float(t[sel][-1]) - fw)
        yfinal = mx.window_mean(t, y, t_final_from, t_end)
        u_final = mx.window_mean(t, u, t_final_from, t_end)
        entry.update(yinit=yinit, yfinal=yfinal)
        try:
            si = mx.step_info(t[sel], y[sel], yinit, yfinal, cfg.settling_threshold, cfg.rise_time_limits)
        except ValueError as exc:
            entry["error"] = str(exc)
            steps.append(entry)
            continue
        im = mx.integral_metrics(t[sel], sp[sel], y[sel], u[sel], u_final)
        entry.update(
            overshoot_pct=si.overshoot_pct,
            undershoot_pct=si.undershoot_pct,
            rise_time_s=si.rise_time_s,
            settling_time_s=si.settling_time_s,
            settled=si.settling_time_s is not None,
            peak_cm=si.peak,
            peak_time_s=si.peak_time_s,
            steady_state_error=after - yfinal,
            iae=_num(im.iae),
            ise=_num(im.ise),
            itae=_num(im.itae),
            control_effort_cm3=_num(im.control_effort_cm3),
            control_tv_cm3s=_num(im.control_tv_cm3s),
            u_final_cm3s=_num(u_final),
        )
        steps.append(entry)

    disturbances: list[dict[str, Any]] = []
    for b in dist:
        t_end = _next_boundary(b.t, bounds, t_last)
        sel = (t >= b.t) & (t < t_end) & np.isfinite(y)
        entry = {"t_start": b.t, "t_end": float(min(t_end, t_last)), "change": b.label}
        if np.count_nonzero(sel) < 3:
            entry["error"] = "fewer than 3 valid samples before the next event"
            disturbances.append(entry)
            continue
        ref = float(sp[sel][0])
        di = mx.disturbance_info(t[sel], y[sel], ref, cfg.recovery_band_cm)
        entry.update(
            reference_cm=di.reference_cm,
            peak_deviation_cm=di.peak_deviation_cm,
            peak_time_s=di.peak_time_s,
            recovery_time_s=di.recovery_time_s,
            recovered=di.recovered,
            recovery_band_cm=di.recovery_band_cm,
            iae=di.iae,
            # A change the level never left the band for (e.g. one the plant model ignores) shows no response.
            effect=abs(di.peak_deviation_cm) > di.recovery_band_cm,
        )
        disturbances.append(entry)

    return {
        "scenario": scenario.name if scenario is not None else None,
        "controller": _algorithm_name(tel),
        "signal": used,
        "signal_description": SIGNAL_TEXT[used],
        "definitions": {
            "settling_threshold": cfg.settling_threshold,
            "rise_time_limits": list(cfg.rise_time_limits),
            "recovery_band_cm": cfg.recovery_band_cm,
            "final_window_s": cfg.final_window_s,
            "reference": "docs/metrics.md",
        },
        "duration_s": t_last - float(t[0]),
        "periods": len(tel),
        "steps": steps,
        "disturbances": disturbances,
        "states": state_summary(tel),
        "levels": level_summary(tel),
        "log": {"messages": tel.counts, "decode_errors": tel.decode_errors, "truth_join": tel.join},
    }


def _algorithm_name(tel: Telemetry) -> str | None:
    alg = tel["algorithm"]
    if alg.size == 0:
        return None
    names = dbc.algorithm_names()
    vals = sorted({names.get(int(a), str(int(a))) for a in np.unique(alg[np.isfinite(alg)])})
    return "+".join(vals)


def state_summary(tel: Telemetry) -> dict[str, Any]:
    t = tel["t"]
    st = tel["state"]
    names = dbc.state_names()
    codes = st.astype(np.int64)
    change = np.ones(codes.size, dtype=bool)
    change[1:] = codes[1:] != codes[:-1]
    transitions = [
        {"t": float(t[i]), "state": names.get(int(codes[i]), str(int(codes[i])))} for i in np.nonzero(change)[0]
    ]
    safe = np.nonzero(st == dbc.state_value("SAFE"))[0]
    first_safe = float(t[safe[0]]) if safe.size else None
    run_idx = np.nonzero(st == dbc.state_value("RUN"))[0]
    first_run = int(run_idx[0]) if run_idx.size else t.size
    fb = tel["fault_bits"]
    ok = np.isfinite(fb)
    word = np.where(ok, fb, 0.0).astype(np.int64)
    bits = int(np.bitwise_or.reduce(word)) if word.size else 0
    startup = int(np.bitwise_or.reduce(word[:first_run])) if first_run > 0 else 0
    # From the first RUN on: the first period each bit is seen (ties in time in bit order, as before).
    first_seen: dict[int, float] = {}
    later = word[first_run:]
    for k in range(32):
        hit = np.nonzero((later >> k) & 1)[0]
        if hit.size:
            first_seen[1 << k] = float(t[first_run + int(hit[0])])
    operation = 0
    for bit in first_seen:
        operation |= bit
    cause = int(tel["safe_cause"][-1]) if t.size else 0
    q_after = None
    if safe.size:
        q = tel["q_cmd"][safe[0] :]
        q_after = float(np.nanmax(np.abs(q))) if q.size else None
    cyc = tel["cycle"][np.isfinite(tel["cycle"])]
    missing = int(np.sum(np.clip(np.diff(cyc) - 1, 0, None))) if cyc.size > 1 else 0
    return {
        "transitions": transitions,
        "final_state": names.get(int(st[-1]), str(int(st[-1]))),
        "first_safe_t": first_safe,
        "safe_cause": cause,
        "fault_bits_seen": bits,
        "fault_bits_startup": startup,
        "fault_bits_in_operation": operation,
        "fault_first_seen": [
            {"t": tt, "bit": bit, "name": describe_faults(bit)}
            for bit, tt in sorted(first_seen.items(), key=lambda x: x[1])
        ],
        "missing_periods": missing,
        "max_abs_q_cmd_in_safe_cm3s": q_after,
        "overruns": int(np.nanmax(tel["overruns"])) if t.size else 0,
        "fuzzy_no_rule_count": int(np.nanmax(tel["fuzzy_no_rule_count"])) if t.size else 0,
    }


def level_summary(tel: Telemetry) -> dict[str, Any]:
    def mx_(col: str) -> float | None:
        x = tel[col]
        x = x[np.isfinite(x)]
        return float(np.max(x)) if x.size else None

    def last_(col: str) -> float | None:
        x = tel[col]
        x = x[np.isfinite(x)]
        return float(x[-1]) if x.size else None

    return {
        "max_h1_cm": mx_("h1"),
        "max_h2_cm": mx_("h2"),
        "max_true_h1_cm": _num(tel.truth_max_h1),
        "max_true_h2_cm": _num(tel.truth_max_h2),
        "spilled1_cm3": last_("spilled1"),
        "spilled2_cm3": last_("spilled2"),
        "has_truth": tel.has_truth,
        # Plant time of its last truth message: when a killed plant really stopped.
        "last_truth_t": float(tel.truth_t[-1]) if tel.truth_t.size else None,
    }
