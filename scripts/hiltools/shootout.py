"""``hil shootout``: every controller of issue 10 on the same scenarios, on the nonlinear rig and the linear plant.

The controllers (``CONTROLLERS``): the paper's PID as the paper has it, two 2DOF SIMC PIDs whose gains come from
an identification of the rig at H2 = 9 cm run now (``identify_rig``), the gain-scheduled PID, a SIMC PID with
static feedforward, the paper-faithful fuzzy PID and the improved one. The scenarios (``SCENARIOS``) are generated
as scenario files (one per plant, scenario and controller, kept in the results folder), run over CAN in lockstep
like ``hil compare``, and measured by the same analysis. Everything the table and the sentences say is computed
from those runs by the pure functions below (``rows_for``, ``step_sentence`` ...), which the host tests check on
synthetic metrics. docs/shootout.md describes it and shows a measured matrix.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import lcmtypes, report
from .scenario import QMAX_CM3S, Scenario, load

REPO = lcmtypes.REPO

# ---- controllers ---------------------------------------------------------------------------------------------

# The identification behind the SIMC gains: a +5 cm^3/s pump step at the steady state of H2 = 9 cm on the
# nonlinear model (tank-plant simulate), as docs/tuning.md section 2.
ID_H2_CM = 9.0
ID_STEP_CM3S = 5.0
ID_T_STEP_S = 10.0
ID_DURATION_S = 150.0
# Setpoint weights of the SIMC PIDs. SIMC chooses none; these are the values d10c's design test
# (tests/unit/controller/test_controller_design.c) found for SIMC gains of the same size: the largest b in steps
# of 0.1 that keeps its steps within 1 % overshoot. c does not matter with the derivative on the measurement.
SIMC_B = {1.0: 0.5, 2.0: 0.4}
OVERSHOOT_OK_PCT = 1.0


@dataclass(frozen=True)
class Controller:
    """One contestant: the controller algorithm and the keys that make it (scenario [controller] set)."""

    key: str
    label: str
    algorithm: str
    sets: dict[str, str]
    note: str  # how its gains were obtained, for the docs


def paper_pid() -> Controller:
    return Controller(
        "paper_pid",
        "paper PID",
        "pid",
        {},
        "Table II (Kp 83.5, Ki 14.5, Kd 120), b = 1, derivative on the error: the controller's defaults",
    )


def simc_controllers(model: Any) -> list[Controller]:
    """The SIMC 2DOF PIDs at tau_c = theta and 2 theta from a SOPDT model, and the 2 theta one + feedforward."""
    from . import tuning

    out = []
    for mult, key in ((1.0, "simc_1"), (2.0, "simc_2")):
        t = tuning.simc(model, mult * model.dead_time_s)
        keys = tuning.controller_keys(t, SIMC_B[mult], 0.0, "on_measurement")
        keys.pop("control.algorithm")
        kp, ki, kd = t.parallel
        tc = "theta" if mult == 1.0 else "2 theta"
        out.append(
            Controller(
                key,
                f"SIMC PID tau_c={'θ' if mult == 1.0 else '2θ'}",
                "pid",
                keys,
                f"SIMC (series form) on the identified SOPDT, tau_c = {tc} = {mult * model.dead_time_s:.3f} s: "
                f"Kp {kp:.2f}, Ki {ki:.3f}, Kd {kd:.1f}, b = {SIMC_B[mult]:g}, derivative on the measurement",
            )
        )
    ff = out[1]
    out.append(
        Controller(
            "simc_2_ff",
            "SIMC 2θ + feedforward",
            "pid",
            {**ff.sets, "control.feedforward": "true"},
            ff.note + ", plus control.feedforward (the steady-state flow of the setpoint)",
        )
    )
    return out


def other_controllers() -> list[Controller]:
    return [
        Controller(
            "scheduled",
            "scheduled PID",
            "scheduled_pid",
            {},
            "scheduled_pid with the default [schedule] (SIMC at Ms = 1.6 at 8 levels, interpolated in H2)",
        ),
        Controller("fuzzy_paper", "fuzzy PID (paper)", "fuzzy", {}, "the paper's 25 rules, fuzzy.rule_base = paper"),
        Controller(
            "fuzzy_improved",
            "fuzzy PID (improved)",
            "fuzzy",
            {"fuzzy.rule_base": "improved"},
            "fuzzy.rule_base = improved (normalised universes, factors on the scheduled gains)",
        ),
    ]


def controllers(model: Any) -> list[Controller]:
    """All contestants, in the table's order (a) .. (f)."""
    simc = simc_controllers(model)
    others = other_controllers()
    return [paper_pid(), simc[0], simc[1], others[0], simc[2], others[1], others[2]]


CONTROLLER_KEYS = ("paper_pid", "simc_1", "simc_2", "scheduled", "simc_2_ff", "fuzzy_paper", "fuzzy_improved")


def identify_rig(build_dir: Path, folder: Path) -> Any:
    """The SOPDT of the nonlinear rig at H2 = 9 cm from a bump test on tank-plant simulate (no bus needed)."""
    from . import identify, loop

    folder.mkdir(parents=True, exist_ok=True)
    lin = loop.linearize(ID_H2_CM, build_dir)
    exe = build_dir / "bin" / "tank-plant"
    cmds, states = folder / "bump_cmds.csv", folder / "bump_states.csv"
    identify.bump_input_csv(cmds, lin["qp_cm3s"], ID_STEP_CM3S, ID_T_STEP_S, ID_DURATION_S)
    cmd = [str(exe), "simulate", "--input", str(cmds), "--output", str(states)]
    cmd += ["--h1", repr(lin["h1_cm"]), "--h2", repr(ID_H2_CM), "--set", f"model.qp_init={lin['qp_cm3s']!r}"]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise identify.IdentifyError(r.stderr.strip() or "tank-plant simulate failed")
    model = identify.fit(identify.load(states), "sopdt")
    identify.save(model, folder / "model_sopdt.json")
    return model


# ---- scenarios -----------------------------------------------------------------------------------------------

# The linear plant of the shoot-out: the paper's design plant with the consistent numerator (docs/paper.md
# section 5), pump lag on. Its operating point is the steady state of H2 = 9 cm; its gain num/den0.
LINEAR_NUM = 0.1251
LINEAR_DEN0 = 0.65295
LINEAR_K1, LINEAR_K12 = 0.23267, 0.6453
H1_OP_CM, H2_OP_CM, Q_OP_CM3S = 13.60, 9.0, 95.64
PLANTS = ("nonlinear", "linear")
# A lockstep period waits time.lockstep_timeout of wall clock for the plant (default 0.2 s) before it goes on
# without data; 84 runs on a loaded machine would meet that now and then and differ for reasons that are not the
# controllers'. The shoot-out's runs wait 10 s, as the golden check's copies of the demo do.
PATIENT_LOCKSTEP = {"time.lockstep_timeout": "10.0"}
IDEAL_SENSORS = {"level1.noise_std": "0.0", "level2.noise_std": "0.0", "level1.quant": "0.0", "level2.quant": "0.0"}


@dataclass(frozen=True)
class Row:
    """One line of the table per controller: which window of a run it measures."""

    key: str  # e.g. step_9_10
    title: str
    kind: str  # step, drain, rest
    index: int = 0  # which step / disturbance of the run


@dataclass(frozen=True)
class Spec:
    """One shoot-out scenario: a run and the table rows it gives."""

    name: str
    description: str
    h2_start_cm: float
    duration_s: float
    timeline: tuple[tuple[float, str, float], ...]  # (t, field, value)
    rows: tuple[Row, ...]
    noise: bool = False  # the plant's default sensors (noise, quantisation) instead of ideal ones
    sensor_delay_s: float = 0.0
    rest_window_s: tuple[float, float] | None = None  # where q_cmd's std and total variation are measured


# Event times leave 5 s at rest after RUN (10 s from 5 cm: on the linear plant the controller's bumpless start
# uses the rig's steady flow, 3.5 cm^3/s off the linear plant's); windows are long enough for every contestant
# to settle or recover in the measured matrix (docs/shootout.md), a slower one shows as not settled.
SCENARIOS: tuple[Spec, ...] = (
    Spec(
        "step_9_10",
        "setpoint 9 -> 10 cm (the paper's step)",
        9.0,
        50.0,
        ((5.0, "setpoint_cm", 10.0),),
        (Row("step_9_10", "step 9 -> 10 cm", "step"),),
    ),
    Spec(
        "step_9_14_9",
        "setpoint 9 -> 14 cm, then back to 9 cm (a large rising and a falling step)",
        9.0,
        115.0,
        ((5.0, "setpoint_cm", 14.0), (60.0, "setpoint_cm", 9.0)),
        (Row("step_9_14", "step 9 -> 14 cm", "step", 0), Row("step_14_9", "falling step 14 -> 9 cm", "step", 1)),
    ),
    Spec(
        "step_5_15",
        "setpoint 5 -> 15 cm (across the operating range)",
        5.0,
        70.0,
        ((10.0, "setpoint_cm", 15.0),),
        (Row("step_5_15", "step 5 -> 15 cm", "step"),),
    ),
    Spec(
        "drain",
        "drain Qd2 = -20 cm^3/s on tank 2 at 5 s, closed at 45 s (the paper's Fig. 10)",
        9.0,
        85.0,
        ((5.0, "qd2", -20.0), (45.0, "qd2", 0.0)),
        (Row("drain", "drain Qd2 = -20 cm^3/s", "drain", 0), Row("drain_close", "drain closed", "drain", 1)),
    ),
    Spec(
        "noise",
        "the plant's default sensors (noise, quantisation): at rest 5-25 s, then setpoint 9 -> 10 cm",
        9.0,
        70.0,
        ((25.0, "setpoint_cm", 10.0),),
        (
            Row("noise_rest", "default sensor noise, at rest", "rest"),
            Row("noise_step", "step 9 -> 10 cm, noisy", "step"),
        ),
        noise=True,
        rest_window_s=(5.0, 25.0),
    ),
    Spec(
        "delay",
        "0.3 s transport delay of the tank-2 sensor (level2.delay), setpoint 9 -> 10 cm",
        9.0,
        50.0,
        ((5.0, "setpoint_cm", 10.0),),
        (Row("delay_step", "step 9 -> 10 cm, 0.3 s sensor delay", "step"),),
        sensor_delay_s=0.3,
    ),
)
SLICE = ("step_9_10",)  # the representative slice CI runs over vcan (all controllers, nonlinear rig)


def steady_point(plant: str, h2_cm: float) -> tuple[float, float]:
    """H1 (cm) and Qp (cm^3/s) at rest at h2_cm on the plant: the rig's steady state, or the linear plant's."""
    from .autotune import steady_state

    if plant == "nonlinear":
        return steady_state(h2_cm)
    q = Q_OP_CM3S + (h2_cm - H2_OP_CM) * LINEAR_DEN0 / LINEAR_NUM
    h1 = H1_OP_CM + LINEAR_K1 * (q - Q_OP_CM3S) + LINEAR_K12 * (h2_cm - H2_OP_CM)
    return h1, q


def _toml_table(d: dict[str, str]) -> str:
    return "{ " + ", ".join(f'"{k}" = {_toml_value(v)}' for k, v in d.items()) + " }"


def _toml_value(v: str) -> str:
    try:
        float(v)
    except ValueError:
        return '"' + v + '"' if v not in ("true", "false") else v
    return v


def scenario_text(spec: Spec, plant: str, ctrl: Controller) -> str:
    """The scenario file of one run (docs/experiments.md format)."""
    h1, qp = steady_point(plant, spec.h2_start_cm)
    psets: dict[str, str] = {} if spec.noise else dict(IDEAL_SENSORS)
    if spec.sensor_delay_s > 0:
        psets["level2.delay"] = repr(spec.sensor_delay_s)
    if plant == "linear":
        psets["linear.num"] = repr(LINEAR_NUM)
    lines = [
        f"# hil shootout: {spec.name} on the {plant} plant with {ctrl.label} (generated; docs/shootout.md)",
        f'name = "{plant}-{spec.name}-{ctrl.key}"',
        f'description = "{spec.description}; {plant} plant; {ctrl.label}"',
        f"duration_s = {spec.duration_s!r}",
        "",
        "[time]",
        'mode = "lockstep"',
        "period_s = 0.01",
        "",
        "[plant]",
        f'model = "{plant}"',
        f"h1_init_cm = {h1:.4f}",
        f"h2_init_cm = {spec.h2_start_cm!r}",
        f"qp_init_cm3s = {qp:.4f}",
        "seed = 1",
    ]
    if psets:
        lines.append(f"set = {_toml_table(psets)}")
    lines += ["", "[controller]", f'algorithm = "{ctrl.algorithm}"', f"setpoint_cm = {spec.h2_start_cm!r}"]
    lines.append(f"set = {_toml_table({**PATIENT_LOCKSTEP, **ctrl.sets})}")
    for t, fld, value in spec.timeline:
        lines += ["", "[[timeline]]", f"t = {t!r}", f"{fld} = {value!r}"]
    return "\n".join(lines) + "\n"


@dataclass
class Plan:
    """The runs of one shoot-out: for each (plant, spec, controller) a generated scenario and a folder."""

    out: Path
    plants: tuple[str, ...]
    specs: tuple[Spec, ...]
    ctrls: tuple[Controller, ...]
    runs: dict[tuple[str, str, str], tuple[Scenario, Path]] = field(default_factory=dict)

    def run_dir(self, plant: str, spec: str, ctrl: str) -> Path:
        return self.out / plant / spec / ctrl


def make_plan(out: Path, plants: Sequence[str], specs: Sequence[Spec], ctrls: Sequence[Controller]) -> Plan:
    plan = Plan(out, tuple(plants), tuple(specs), tuple(ctrls))
    sdir = out / "scenarios"
    sdir.mkdir(parents=True, exist_ok=True)
    for plant in plants:
        for spec in specs:
            for c in ctrls:
                path = sdir / f"{plant}-{spec.name}-{c.key}.toml"
                path.write_text(scenario_text(spec, plant, c))
                plan.runs[(plant, spec.name, c.key)] = (load(str(path)), plan.run_dir(plant, spec.name, c.key))
    return plan


# ---- measurements (pure: metrics.json dicts and telemetry columns in, numbers out) ---------------------------

SAT_TOL_CM3S = 0.01


def high_high_bit() -> int:
    """The controller's HIGH_HIGH fault bit (the interlock that forces the pump off), from the LCM types."""
    from .lcmtypes import fault_names

    return next((bit for bit, name in fault_names().items() if name == "HIGH_HIGH"), 0)


def window_stats(cols: dict[str, np.ndarray], t0: float, t1: float) -> dict[str, float | None]:
    """q_cmd over [t0, t1): total variation (counting the change from the last sample before t0, so the jump an
    event causes at once is in it), std, and the time the pump command sat at 0 or its limit (s)."""
    t = cols["t"]
    ok = np.isfinite(cols["q_cmd"])
    sel = (t >= t0) & (t < t1) & ok
    q = cols["q_cmd"][sel]
    if q.size < 2:
        return {"tv_cm3s": None, "q_std_cm3s": None, "sat_s": None, "interlock_s": None}
    before = cols["q_cmd"][(t < t0) & ok]
    qtv = np.concatenate((before[-1:], q))
    h = float(np.median(np.diff(t[sel])))
    sat = int(np.count_nonzero((q <= SAT_TOL_CM3S) | (q >= QMAX_CM3S - SAT_TOL_CM3S)))
    return {
        "tv_cm3s": float(np.sum(np.abs(np.diff(qtv)))),
        "q_std_cm3s": float(np.std(q)),
        "sat_s": sat * h,
        "interlock_s": interlock_time(cols, sel, h),
    }


def interlock_time(cols: dict[str, np.ndarray], sel: np.ndarray, h: float) -> float | None:
    """Time (s) the high-high interlock was active in the window: the pump forced off because H1 was too high."""
    if "fault_bits" not in cols:
        return None
    bit = high_high_bit()
    bits = cols["fault_bits"][sel]
    bits = bits[np.isfinite(bits)].astype(np.int64)
    return float(np.count_nonzero(bits & bit)) * h if bit else None


def unmeasured() -> dict[str, Any]:
    """A row's figures before (or without) a run: all None, measured False."""
    keys = ("overshoot_pct", "settling_time_s", "rise_time_s", "recovery_time_s", "peak_deviation_cm", "iae")
    out: dict[str, Any] = dict.fromkeys(keys + ("tv_cm3s", "q_std_cm3s", "sat_s", "interlock_s"))
    out["measured"] = False
    return out


def measure(row: Row, spec: Spec, m: dict[str, Any], cols: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """The table's figures of one row for one run (None where a figure does not apply or was not reached)."""
    out = unmeasured()
    if row.kind == "rest":
        if cols is not None and spec.rest_window_s is not None:
            out.update(window_stats(cols, *spec.rest_window_s))
            out["measured"] = out["q_std_cm3s"] is not None
        return out
    items = [x for x in m.get("steps" if row.kind == "step" else "disturbances", []) if "error" not in x]
    if row.index >= len(items):
        return out
    x = items[row.index]
    t0 = float(x["t_step"] if row.kind == "step" else x["t_start"])
    t1 = float(x["t_end"])
    if row.kind == "step":
        out.update(
            overshoot_pct=x.get("overshoot_pct"),
            settling_time_s=x.get("settling_time_s"),
            rise_time_s=x.get("rise_time_s"),
            iae=x.get("iae"),
        )
    else:
        out.update(
            recovery_time_s=x.get("recovery_time_s") if x.get("recovered") else None,
            peak_deviation_cm=x.get("peak_deviation_cm"),
            iae=x.get("iae"),
        )
    if cols is not None:
        w = window_stats(cols, t0, t1)
        out.update(tv_cm3s=w["tv_cm3s"], sat_s=w["sat_s"], interlock_s=w["interlock_s"])
    out["measured"] = True
    return out


def _num(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(float(x)) else None


def _f(x: Any, digits: int, unit: str = "") -> str:
    v = _num(x)
    return "-" if v is None else f"{v:.{digits}f}{unit}"


def _names(xs: list[str]) -> str:
    return xs[0] if len(xs) == 1 else ", ".join(xs[:-1]) + " and " + xs[-1]


def step_sentence(title: str, res: dict[str, dict[str, Any]]) -> str:
    """Which controller is best on a step (shortest settling within 1 % overshoot) and where the others lose."""
    got = {k: v for k, v in res.items() if v.get("measured")}
    if not got:
        return f"{title}: no run measured this step."
    settled = {k: v for k, v in got.items() if _num(v["settling_time_s"]) is not None}
    unsettled = sorted(k for k in got if k not in settled)
    ok = {k: v for k, v in settled.items() if (_num(v["overshoot_pct"]) or 0.0) <= OVERSHOOT_OK_PCT}
    parts = []
    if ok:
        best = min(ok, key=lambda k: (ok[k]["settling_time_s"], ok[k]["overshoot_pct"] or 0.0))
        b = ok[best]
        parts.append(
            f"{title}: best is {best}, the fastest to settle within {OVERSHOOT_OK_PCT:g} % overshoot "
            f"({b['settling_time_s']:.1f} s, {b['overshoot_pct']:.2f} % overshoot, TV(u) {_f(b['tv_cm3s'], 0)})"
        )
    elif settled:
        best = min(settled, key=lambda k: settled[k]["settling_time_s"])
        b = settled[best]
        parts.append(
            f"{title}: no controller stays within {OVERSHOOT_OK_PCT:g} % overshoot; {best} settles first "
            f"({b['settling_time_s']:.1f} s at {b['overshoot_pct']:.2f} %)"
        )
    else:
        best = ""
        parts.append(f"{title}: no controller settled within the 2 % band in the window")
    if settled:
        fastest = min(settled, key=lambda k: settled[k]["settling_time_s"])
        f = settled[fastest]
        if fastest != best:
            parts.append(
                f"{fastest} settles sooner ({f['settling_time_s']:.1f} s) but overshoots {f['overshoot_pct']:.2f} %"
            )
        slowest = max(settled, key=lambda k: settled[k]["settling_time_s"])
        if slowest not in (best, fastest) and not unsettled:
            parts.append(f"slowest is {slowest} ({settled[slowest]['settling_time_s']:.1f} s)")
    if unsettled:
        parts.append(f"{_names(unsettled)} did not settle within 2 % before the window ended")
    tripped = sorted(k for k, v in got.items() if (_num(v.get("interlock_s")) or 0.0) > 0.0)
    if tripped:
        parts.append(
            f"{_names(tripped)} drove tank 1 into the high-high interlock (pump forced off for "
            + ", ".join(f"{got[k]['interlock_s']:.2f} s" for k in tripped)
            + ")"
        )
    worst_os = max(got, key=lambda k: _num(got[k]["overshoot_pct"]) or 0.0)
    w = got[worst_os]
    if (_num(w["overshoot_pct"]) or 0.0) > OVERSHOOT_OK_PCT and worst_os != best:
        why = ""
        if (_num(w["sat_s"]) or 0.0) > 0.0:
            why = f", its pump command at a limit for {w['sat_s']:.2f} s"
        parts.append(f"largest overshoot: {worst_os} ({w['overshoot_pct']:.1f} %{why})")
    return "; ".join(parts) + "."


def drain_sentence(title: str, res: dict[str, dict[str, Any]]) -> str:
    """Which controller recovers first from a load change and which deviates least; where the others lose."""
    got = {k: v for k, v in res.items() if v.get("measured")}
    if not got:
        return f"{title}: no run measured this disturbance."
    rec = {k: v for k, v in got.items() if _num(v["recovery_time_s"]) is not None}
    norec = sorted(k for k in got if k not in rec)
    parts = []
    if rec:
        best = min(rec, key=lambda k: (rec[k]["recovery_time_s"], abs(rec[k]["peak_deviation_cm"] or 0.0)))
        b = rec[best]
        parts.append(
            f"{title}: best is {best}, back within the band first ({b['recovery_time_s']:.1f} s, peak "
            f"{b['peak_deviation_cm']:+.3f} cm)"
        )
        slowest = max(rec, key=lambda k: rec[k]["recovery_time_s"])
        if slowest != best:
            parts.append(f"slowest to recover is {slowest} ({rec[slowest]['recovery_time_s']:.1f} s)")
    else:
        best = ""
        parts.append(f"{title}: no controller got back within the band")
    peaks = {k: abs(v["peak_deviation_cm"]) for k, v in got.items() if _num(v["peak_deviation_cm"]) is not None}
    if peaks:
        least = min(peaks, key=lambda k: peaks[k])
        most = max(peaks, key=lambda k: peaks[k])
        if least != best:
            parts.append(f"smallest peak deviation: {least} ({peaks[least]:.3f} cm)")
        if most != least:
            parts.append(f"largest: {most} ({peaks[most]:.3f} cm)")
    if norec:
        parts.append(f"{_names(norec)} did not get back within the band before the window ended")
    return "; ".join(parts) + "."


def rest_sentence(title: str, res: dict[str, dict[str, Any]]) -> str:
    """Which controller passes the least sensor noise to the pump at rest, and which the most."""
    got = {k: v for k, v in res.items() if v.get("measured") and _num(v["q_std_cm3s"]) is not None}
    if not got:
        return f"{title}: no run measured the rest window."
    quiet = min(got, key=lambda k: got[k]["q_std_cm3s"])
    loud = max(got, key=lambda k: got[k]["q_std_cm3s"])
    q, lo = got[quiet], got[loud]
    s = (
        f"{title}: quietest pump is {quiet} (q_cmd std {q['q_std_cm3s']:.2f} cm^3/s, TV {_f(q['tv_cm3s'], 0)} "
        f"cm^3/s over the window)"
    )
    if loud != quiet:
        ratio = lo["q_std_cm3s"] / q["q_std_cm3s"] if q["q_std_cm3s"] > 0 else math.inf
        s += f"; noisiest is {loud} (std {lo['q_std_cm3s']:.2f}, TV {_f(lo['tv_cm3s'], 0)}, {ratio:.1f} times the std)"
    return s + "."


def sentence(row: Row, res: dict[str, dict[str, Any]]) -> str:
    if row.kind == "step":
        return step_sentence(row.title, res)
    if row.kind == "drain":
        return drain_sentence(row.title, res)
    return rest_sentence(row.title, res)


def primary(row: Row, v: dict[str, Any]) -> float:
    """The figure a row ranks by (lower is better; inf when not reached): settling, recovery or q_cmd std."""
    key = {"step": "settling_time_s", "drain": "recovery_time_s", "rest": "q_std_cm3s"}[row.kind]
    x = _num(v.get(key))
    return math.inf if x is None else x


def losses(rows: Sequence[Row], table: dict[str, dict[str, dict[str, Any]]]) -> dict[str, list[str]]:
    """Per controller, the rows where it is last on the row's figure or overshoots more than 1 %."""
    out: dict[str, list[str]] = {}
    for row in rows:
        res = {k: v for k, v in table.get(row.key, {}).items() if v.get("measured")}
        if len(res) < 2:
            continue
        worst = max(primary(row, v) for v in res.values())
        for k, v in res.items():
            why = []
            if primary(row, v) >= worst and worst > min(primary(row, x) for x in res.values()):
                why.append("last" if math.isfinite(worst) else "never reached")
            if row.kind == "step" and (_num(v["overshoot_pct"]) or 0.0) > OVERSHOOT_OK_PCT:
                why.append(f"{v['overshoot_pct']:.1f} % overshoot")
            if why:
                out.setdefault(k, []).append(f"{row.title} ({', '.join(why)})")
    return out


def pareto_points(rows: Sequence[Row], table: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, float]]:
    """Per controller the four objectives over the rows: worst step overshoot, mean step settling, mean drain
    recovery, mean TV(u) over the steps (inf where a step never settled or a drain never recovered)."""
    ctrls = sorted({k for r in rows for k in table.get(r.key, {})})
    out = {}
    for c in ctrls:
        os_, st, rc, tv = [], [], [], []
        for r in rows:
            v = table.get(r.key, {}).get(c)
            if v is None or not v.get("measured"):
                continue
            if r.kind == "step":
                os_.append(_num(v["overshoot_pct"]) or 0.0)
                st.append(primary(r, v))
                tv.append(_num(v["tv_cm3s"]) or 0.0)
            elif r.kind == "drain":
                rc.append(primary(r, v))
        out[c] = {
            "overshoot_pct": max(os_) if os_ else math.nan,
            "settling_s": float(np.mean(st)) if st else math.nan,
            "recovery_s": float(np.mean(rc)) if rc else math.nan,
            "tv_cm3s": float(np.mean(tv)) if tv else math.nan,
        }
    return out


def nondominated(points: dict[str, dict[str, float]]) -> list[str]:
    """The controllers no other one beats on every objective at once (lower is better; NaN objectives skipped)."""

    def dominates(a: dict[str, float], b: dict[str, float]) -> bool:
        keys = [k for k in a if not (math.isnan(a[k]) or math.isnan(b[k]))]
        return bool(keys) and all(a[k] <= b[k] for k in keys) and any(a[k] < b[k] for k in keys)

    return [c for c in points if not any(dominates(points[o], points[c]) for o in points if o != c)]


def versus(row: Row, a: dict[str, Any] | None, b: dict[str, Any] | None) -> str:
    """'better', 'worse', 'mixed' or 'same' for controller a against b on one row (steps: overshoot within 1 %
    and settling; drains: recovery and peak; rest: std and TV of q_cmd)."""
    if a is None or b is None or not a.get("measured") or not b.get("measured"):
        return "not measured"
    if row.kind == "step":
        pairs = [
            (max(_num(a["overshoot_pct"]) or 0.0, OVERSHOOT_OK_PCT), max(_num(b["overshoot_pct"]) or 0.0, 1.0)),
            (primary(row, a), primary(row, b)),
        ]
    elif row.kind == "drain":
        pairs = [(primary(row, a), primary(row, b)), (abs(a["peak_deviation_cm"]), abs(b["peak_deviation_cm"]))]
    else:
        pairs = [(a["q_std_cm3s"], b["q_std_cm3s"]), (a["tv_cm3s"], b["tv_cm3s"])]
    rel = 0.02  # differences under 2 % are a tie
    wins = sum(1 for x, y in pairs if x < y and not math.isclose(x, y, rel_tol=rel))
    lose = sum(1 for x, y in pairs if x > y and not math.isclose(x, y, rel_tol=rel))
    if wins and not lose:
        return "better"
    if lose and not wins:
        return "worse"
    return "mixed" if wins else "same"


# ---- the report ----------------------------------------------------------------------------------------------

COLUMNS = (
    ("overshoot_pct", "Overshoot %", 2),
    ("settling_time_s", "Settling 2 % (s)", 1),
    ("recovery_time_s", "Recovery 0.05 cm (s)", 1),
    ("peak_deviation_cm", "Peak dev. (cm)", 3),
    ("tv_cm3s", "TV(u) (cm³/s)", 0),
    ("q_std_cm3s", "q_cmd std at rest (cm³/s)", 2),
    ("sat_s", "Pump at a limit (s)", 2),
    ("interlock_s", "High-high interlock (s)", 2),
)


def table_markdown(
    plant: str, rows: Sequence[Row], ctrls: Sequence[Controller], table: dict[str, dict[str, dict[str, Any]]]
) -> list[str]:
    out = [
        f"| Scenario ({plant}) | Controller | " + " | ".join(n for _, n, _ in COLUMNS) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
    ]
    for row in rows:
        for c in ctrls:
            v = table.get(row.key, {}).get(c.key)
            if v is None:
                continue
            cells = []
            for key, _, digits in COLUMNS:
                if not v.get("measured"):
                    cells.append("no run")
                elif key == "settling_time_s" and row.kind == "step" and v.get(key) is None:
                    cells.append("not settled")
                elif key == "recovery_time_s" and row.kind == "drain" and v.get(key) is None:
                    cells.append("not recovered")
                else:
                    cells.append(_f(v.get(key), digits))
            out.append(f"| {row.title} | {c.label} | " + " | ".join(cells) + " |")
    return out


def cell(row: Row, v: dict[str, Any] | None) -> str:
    """One controller's figures on one row of the compact matrix: overshoot / settling of a step, recovery / peak
    of a load change, std / TV of q_cmd at rest."""
    if v is None or not v.get("measured"):
        return "no run"
    if row.kind == "step":
        st = "not settled" if _num(v["settling_time_s"]) is None else f"{v['settling_time_s']:.1f} s"
        return f"{_f(v['overshoot_pct'], 1)} % / {st}"
    if row.kind == "drain":
        rec = "not recovered" if _num(v["recovery_time_s"]) is None else f"{v['recovery_time_s']:.1f} s"
        return f"{rec} / {_f(v['peak_deviation_cm'], 2)} cm"
    return f"{_f(v['q_std_cm3s'], 2)} / {_f(v['tv_cm3s'], 0)}"


def matrix_markdown(
    plant: str, rows: Sequence[Row], ctrls: Sequence[Controller], table: dict[str, dict[str, dict[str, Any]]]
) -> list[str]:
    """The compact table: one line per row, one column per controller (the README's)."""
    out = [
        f"| {plant} plant | " + " | ".join(c.label for c in ctrls) + " |",
        "|---|" + "---|" * len(ctrls),
    ]
    units = {"step": "overshoot / settling 2 %", "drain": "recovery / peak", "rest": "q_cmd std / TV, cm³/s"}
    for row in rows:
        res = table.get(row.key)
        if res is None:
            continue
        out.append(
            f"| {row.title} ({units[row.kind]}) | " + " | ".join(cell(row, res.get(c.key)) for c in ctrls) + " |"
        )
    return out


def _labelled(res: dict[str, dict[str, Any]], ctrls: Sequence[Controller]) -> dict[str, dict[str, Any]]:
    names = {c.key: c.label for c in ctrls}
    return {names.get(k, k): v for k, v in res.items()}


def report_markdown(
    plan_plants: Sequence[str],
    specs: Sequence[Spec],
    ctrls: Sequence[Controller],
    tables: dict[str, dict[str, dict[str, dict[str, Any]]]],
    figures: dict[str, str],
    model_text: str,
) -> str:
    rows = [r for s in specs for r in s.rows]
    names = {c.key: c.label for c in ctrls}
    L = [
        "# Controller shoot-out",
        "",
        "Every controller on the same scenarios over CAN in lockstep (`scripts/hil shootout`; docs/shootout.md). "
        "Metrics on the plant's true H2 (docs/metrics.md): overshoot and the 2 % settling time of each step, the "
        "time back within +-0.05 cm for good after a load change, TV(u) = sum |q_cmd[k] - q_cmd[k-1]| over the "
        "measured window, and the time the pump command sat at 0 or 300 cm³/s in it.",
        "",
        f"SIMC gains from the identification: {model_text}",
        "",
        "Controllers:",
        "",
    ]
    L += [f"- **{c.label}** (`{c.key}`): {c.note}." for c in ctrls]
    L.append("")
    for plant in plan_plants:
        table = tables.get(plant, {})
        L += [f"## {plant} plant", ""]
        if plant == "linear":
            L += [
                f"The paper's design plant with the consistent numerator (`linear.num = {LINEAR_NUM}`, eq. (26) "
                "corrected, pump lag Tc = 1 s on; docs/paper.md section 5).",
                "",
            ]
        L += matrix_markdown(plant, rows, ctrls, table) + ["", "All figures:", ""]
        L += table_markdown(plant, rows, ctrls, table) + [""]
        L += ["Per scenario (generated from the numbers above):", ""]
        for row in rows:
            if row.key in table:
                L.append("- " + sentence(row, _labelled(table[row.key], ctrls)))
        L.append("")
        lost = losses(rows, table)
        if lost:
            L += ["Where each loses (last on the row's figure, or more than 1 % overshoot):", ""]
            for c in ctrls:
                if c.key in table_keys(table):
                    L.append(f"- {c.label}: " + ("; ".join(lost[c.key]) if c.key in lost else "nowhere") + ".")
            L.append("")
        pts = pareto_points(rows, table)
        if pts:
            front = nondominated(pts)
            L += [
                "Pareto view (worst step overshoot, mean step settling, mean drain recovery, mean TV(u) of the steps; "
                "lower is better): not beaten on all four at once by any other controller: "
                + ", ".join(names.get(k, k) for k in front)
                + ".",
                "",
            ]
            if f"{plant}_pareto" in figures:
                L += [f"![Pareto view, {plant}]({figures[plant + '_pareto']})", ""]
        L += improved_vs_simc(rows, table, names) + [""]
        for spec in specs:
            key = f"{plant}_{spec.name}"
            if key in figures:
                L += [f"![{spec.name}, {plant}]({figures[key]})", ""]
    return "\n".join(L) + "\n"


def table_keys(table: dict[str, dict[str, dict[str, Any]]]) -> set[str]:
    return {k for res in table.values() for k in res}


def improved_vs_simc(
    rows: Sequence[Row], table: dict[str, dict[str, dict[str, Any]]], names: dict[str, str]
) -> list[str]:
    """The improved fuzzy PID against each SIMC PID, row by row."""
    if not any("fuzzy_improved" in table.get(r.key, {}) for r in rows):
        return []
    L = [
        "Improved fuzzy PID against the SIMC PIDs (steps: overshoot above 1 % and settling; drains: recovery and "
        "peak; rest: std and TV of q_cmd; a 2 % difference is a tie):",
        "",
        "| Scenario | improved fuzzy PID | vs " + " | vs ".join(names.get(k, k) for k in ("simc_1", "simc_2")) + " |",
        "|---|---|---|---|",
    ]
    for r in rows:
        res = table.get(r.key, {})
        f = res.get("fuzzy_improved")
        if f is None or not f.get("measured"):
            continue
        if r.kind == "step":
            mine = f"{_f(f['overshoot_pct'], 2)} %, {_f(f['settling_time_s'], 1)} s"
        elif r.kind == "drain":
            mine = f"{_f(f['recovery_time_s'], 1)} s, {_f(f['peak_deviation_cm'], 3)} cm"
        else:
            mine = f"std {_f(f['q_std_cm3s'], 2)}, TV {_f(f['tv_cm3s'], 0)}"
        cells = [versus(r, f, res.get(k)) for k in ("simc_1", "simc_2")]
        L.append(f"| {r.title} | {mine} | " + " | ".join(cells) + " |")
    return L


# ---- plots ---------------------------------------------------------------------------------------------------

COLORS = {
    "paper_pid": "tab:blue",
    "simc_1": "tab:green",
    "simc_2": "tab:olive",
    "scheduled": "tab:purple",
    "simc_2_ff": "tab:cyan",
    "fuzzy_paper": "tab:red",
    "fuzzy_improved": "tab:orange",
}


def scenario_figure(
    runs: dict[str, dict[str, np.ndarray]], labels: dict[str, str], title: str, path: Path, signal: str
) -> None:
    """H2 and q_cmd of every controller on one scenario."""
    import matplotlib.pyplot as plt

    from . import plots  # noqa: F401  (selects the Agg backend)

    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    first = next(iter(runs.values()))
    axes[0].plot(first["t"], first["setpoint"], "k--", lw=1, label="setpoint")
    for key, cols in runs.items():
        color = COLORS.get(key)
        axes[0].plot(cols["t"], cols[signal], lw=1.2, color=color, label=labels.get(key, key))
        axes[1].plot(cols["t"], cols["q_cmd"], lw=0.8, color=color, label=labels.get(key, key))
    axes[0].set_ylabel("H2 (plant truth), cm" if signal == "true_h2" else "H2, cm")
    axes[0].set_title(title)
    axes[1].set_ylabel("q_cmd, cm^3/s")
    axes[1].set_xlabel("controller time, s")
    for a in axes:
        a.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def pareto_figure(points: dict[str, dict[str, float]], labels: dict[str, str], title: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    from . import plots  # noqa: F401

    front = set(nondominated(points))
    pairs = (
        ("settling_s", "overshoot_pct", "mean step settling, s", "worst step overshoot, %"),
        ("recovery_s", "overshoot_pct", "mean drain recovery, s", "worst step overshoot, %"),
        ("settling_s", "tv_cm3s", "mean step settling, s", "mean step TV(u), cm^3/s"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
    for ax, (xk, yk, xl, yl) in zip(axes, pairs, strict=True):
        for key, p in points.items():
            x, y = p[xk], p[yk]
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            ax.scatter(
                [x], [y], color=COLORS.get(key), s=60 if key in front else 25, marker="o" if key in front else "x"
            )
            ax.annotate(labels.get(key, key), (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.3)
    axes[1].set_title(title + " (dots: not beaten on all four objectives; x: beaten)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ---- running and aggregating ---------------------------------------------------------------------------------


def collect(plan: Plan) -> tuple[dict[str, dict[str, dict[str, dict[str, Any]]]], dict[str, dict[str, Any]]]:
    """plant -> row -> controller -> figures, from the run folders; and the telemetry per run (for the plots)."""
    from .telemetry import read_csv

    tables: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    cols_all: dict[str, dict[str, Any]] = {}
    for (plant, spec_name, ckey), (_, run_dir) in plan.runs.items():
        spec = next(s for s in plan.specs if s.name == spec_name)
        mpath, tpath = run_dir / "metrics.json", run_dir / "telemetry.csv"
        m = json.loads(mpath.read_text()) if mpath.exists() else {}
        cols = read_csv(tpath) if tpath.exists() else None
        if cols is not None:
            cols_all.setdefault(f"{plant}_{spec_name}", {})[ckey] = cols
        for row in spec.rows:
            v = measure(row, spec, m, cols) if m else unmeasured()
            tables.setdefault(plant, {}).setdefault(row.key, {})[ckey] = v
    return tables, cols_all


def aggregate(plan: Plan, model_text: str) -> None:
    """shootout.md, shootout.json and the figures from the run folders."""
    tables, cols_all = collect(plan)
    labels = {c.key: c.label for c in plan.ctrls}
    figures: dict[str, str] = {}
    for plant in plan.plants:
        for spec in plan.specs:
            key = f"{plant}_{spec.name}"
            runs = cols_all.get(key)
            if not runs:
                continue
            signal = "true_h2" if all(np.any(np.isfinite(c["true_h2"])) for c in runs.values()) else "h2"
            name = f"shootout_{key}.png"
            scenario_figure(runs, labels, f"{spec.description} ({plant} plant)", plan.out / name, signal)
            figures[key] = name
        rows = [r for s in plan.specs for r in s.rows]
        pts = pareto_points(rows, tables.get(plant, {}))
        if pts:
            name = f"shootout_{plant}_pareto.png"
            pareto_figure(pts, labels, f"{plant} plant", plan.out / name)
            figures[f"{plant}_pareto"] = name
    text = report_markdown(plan.plants, plan.specs, plan.ctrls, tables, figures, model_text)
    (plan.out / "shootout.md").write_text(text)
    rows = [r for s in plan.specs for r in s.rows]
    report.write_json(
        plan.out / "shootout.json",
        {
            "model": model_text,
            "controllers": [
                {"key": c.key, "label": c.label, "algorithm": c.algorithm, "set": c.sets, "note": c.note}
                for c in plan.ctrls
            ],
            "scenarios": [
                {"name": s.name, "description": s.description, "rows": [r.key for r in s.rows]} for s in plan.specs
            ],
            "tables": tables,
            "sentences": {
                plant: {
                    r.key: sentence(r, _labelled(tables[plant][r.key], plan.ctrls))
                    for r in rows
                    if r.key in tables.get(plant, {})
                }
                for plant in plan.plants
            },
            "pareto": {plant: pareto_points(rows, tables.get(plant, {})) for plant in plan.plants},
            "figures": figures,
        },
    )
    print_table(plan, tables)
    print(f"\nhil: shoot-out in {plan.out / 'shootout.md'}", file=sys.stderr)


def print_table(plan: Plan, tables: dict[str, dict[str, dict[str, dict[str, Any]]]]) -> None:
    for plant in plan.plants:
        print(f"\nshoot-out, {plant} plant")
        print(f"{'scenario':<38}{'controller':<24}{'OS %':>7}{'settle s':>10}{'recov s':>9}{'TV(u)':>8}{'std':>7}")
        for spec in plan.specs:
            for row in spec.rows:
                for c in plan.ctrls:
                    v = tables.get(plant, {}).get(row.key, {}).get(c.key)
                    if v is None:
                        continue
                    print(
                        f"{row.title[:37]:<38}{c.label[:23]:<24}{_f(v.get('overshoot_pct'), 2):>7}"
                        f"{_f(v.get('settling_time_s'), 1):>10}{_f(v.get('recovery_time_s'), 1):>9}"
                        f"{_f(v.get('tv_cm3s'), 0):>8}{_f(v.get('q_std_cm3s'), 2):>7}"
                    )


def select(names: Sequence[str] | None, known: Sequence[str], what: str) -> list[str]:
    if not names:
        return list(known)
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(f"{what} {', '.join(bad)}: not known; allowed: {', '.join(known)}")
    return list(names)


def model_summary(model: Any) -> str:
    return (
        f"SOPDT K = {model.gain_cm_per_cm3s:.4f} cm per cm³/s, tau1 = {model.tau1_s:.2f} s, tau2 = "
        f"{model.tau2_s:.2f} s, theta = {model.dead_time_s:.3f} s (bump +{ID_STEP_CM3S:g} cm³/s at H2 = "
        f"{ID_H2_CM:g} cm on the nonlinear model, `hil identify --simulate --h2 9 --step 5`)"
    )


def copy_figures(out: Path, dest: Path) -> list[Path]:
    """The figures of a shoot-out into dest (docs/img for the README)."""
    dest.mkdir(parents=True, exist_ok=True)
    done = []
    for png in sorted(out.glob("shootout_*.png")):
        shutil.copy2(png, dest / png.name)
        done.append(dest / png.name)
    return done


def add_parser(sub: Any, add_run_options: Any) -> None:
    p = sub.add_parser(
        "shootout",
        help="every controller (paper PID, SIMC PIDs, scheduled PID, feedforward, both fuzzy PIDs) on the same "
        "scenarios, both plants",
        description="Identifies the rig at H2 = 9 cm (SIMC gains), generates one scenario file per plant, "
        "scenario and controller, runs them over CAN in lockstep (like hil compare, --jobs at once in sandboxes "
        "of their own where there is no vcan0) and writes shootout.md (one table, one sentence per scenario, "
        "where each controller loses, the improved fuzzy PID against SIMC), shootout.json, one figure per "
        "scenario and a Pareto view. docs/shootout.md.",
    )
    p.add_argument(
        "--scenario",
        action="append",
        default=None,
        metavar="NAME",
        help=f"only these scenarios (repeatable; default all: {', '.join(s.name for s in SCENARIOS)})",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=None,
        metavar="KEY",
        dest="contestant",
        help=f"only these controllers (repeatable; default all: {', '.join(CONTROLLER_KEYS)})",
    )
    p.add_argument(
        "--plant",
        action="append",
        default=None,
        choices=PLANTS,
        help="only these plants (repeatable; default both)",
    )
    p.add_argument("--slice", action="store_true", help="the CI slice: step_9_10, all controllers, nonlinear rig")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/shootout-<timestamp>/)")
    p.add_argument(
        "--jobs",
        "-j",
        type=int,
        default=None,
        help="runs at once, each in a scripts/vcan-sandbox of its own (default: the number of CPUs, at most 4); "
        "with vcan0 on the host they go one at a time",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="with --out of an earlier shoot-out: rerun only the runs that have no metrics.json yet",
    )
    p.add_argument("--docs-img", type=Path, default=None, help="also copy the figures into this folder")
    p.add_argument(
        "--sil",
        action="store_true",
        help="software in the loop: every run in build/bin/tank-sil (same frames, bit for bit the lockstep HIL "
        "telemetry), one after another in this process; no sandbox needed (docs/sil.md)",
    )
    add_run_options(p)


def parse_selection(args: argparse.Namespace) -> tuple[list[str], list[Spec], list[str]]:
    if args.slice:
        return ["nonlinear"], [s for s in SCENARIOS if s.name in SLICE], list(CONTROLLER_KEYS)
    plants = select(args.plant, PLANTS, "plant")
    names = select(args.scenario, [s.name for s in SCENARIOS], "scenario")
    ckeys = select(args.contestant, CONTROLLER_KEYS, "controller")
    return plants, [s for s in SCENARIOS if s.name in names], ckeys
