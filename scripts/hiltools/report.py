"""Everything a run or an analysis writes into its output folder: telemetry.csv, metrics.json, plots, report.md."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from . import analysis
from .lcmtypes import describe_faults
from .scenario import Scenario
from .telemetry import Telemetry, write_csv

LOG_NAME = "run.lcmlog"
BUS_LOG_NAME = "bus.log"


def _f(x: Any, digits: int = 2, unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        if not math.isfinite(float(x)):
            return "-"
        return f"{x:.{digits}f}{unit}"
    return str(x)


def _clean(obj: Any) -> Any:
    """JSON cannot hold NaN: None instead."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_clean(obj), indent=2) + "\n")


def steps_table(steps: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| t step, s | setpoint, cm | overshoot | rise 10-90 % | settling 2 % | steady-state error | IAE, cm s "
        "| ISE, cm^2 s | ITAE, cm s^2 | effort, cm^3 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in steps:
        if "error" in s:
            lines.append(
                f"| {_f(s['t_step'])} | {s['setpoint_from']:g} -> {s['setpoint_to']:g} | "
                f"not measured: {s['error']} | | | | | | | |"
            )
            continue
        settling = _f(s["settling_time_s"], 2, " s") if s["settled"] else "not settled"
        lines.append(
            f"| {_f(s['t_step'])} | {s['setpoint_from']:g} -> {s['setpoint_to']:g} | {_f(s['overshoot_pct'], 1, ' %')} "
            f"| {_f(s['rise_time_s'], 2, ' s')} | {settling} | {_f(s['steady_state_error'], 4, ' cm')} "
            f"| {_f(s['iae'], 3)} | {_f(s['ise'], 3)} | {_f(s['itae'], 2)} | {_f(s['control_effort_cm3'], 1)} |"
        )
    return lines


def disturbances_table(dists: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| t, s | change | peak deviation | at | recovery (band) | IAE, cm s |",
        "|---|---|---|---|---|---|",
    ]
    for d in dists:
        if "error" in d:
            lines.append(f"| {_f(d['t_start'])} | {d['change']} | not measured: {d['error']} | | | |")
            continue
        rec = (
            f"{_f(d['recovery_time_s'], 2, ' s')} (+-{d['recovery_band_cm']:g} cm)"
            if d["recovered"]
            else f"not recovered (+-{d['recovery_band_cm']:g} cm)"
        )
        if not d.get("effect", True):
            rec = f"no measurable effect (never outside +-{d['recovery_band_cm']:g} cm)"
        lines.append(
            f"| {_f(d['t_start'])} | {d['change']} | {_f(d['peak_deviation_cm'], 3, ' cm')} "
            f"| +{_f(d['peak_time_s'], 2, ' s')} | {rec} | {_f(d['iae'], 3)} |"
        )
    return lines


def _draw(cols: Any, result: dict[str, Any], title: str, out_dir: Path, pngs: list[tuple[str, str]]) -> None:
    """The run's PNG plots, appended to pngs as (caption, file name). matplotlib is imported here, not at the
    module's import, so a run without plots does not pay for it."""
    from . import plots

    plots.overview(cols, title, out_dir / "overview.png")
    pngs.append(("Levels, pump flow, gains and state", "overview.png"))
    thr = result["definitions"]["settling_threshold"]
    ycol = "true_h2" if result["signal"] == "truth" else "h2"
    for k, s in enumerate(result["steps"], 1):
        name = f"step_{k}.png"
        plots.step_zoom(
            cols, s, thr, f"{title}: step {k} ({s['setpoint_from']:g} -> {s['setpoint_to']:g} cm)", out_dir / name, ycol
        )
        pngs.append((f"Step {k}", name))
    for k, d in enumerate(result["disturbances"], 1):
        name = f"disturbance_{k}.png"
        plots.disturbance_zoom(cols, d, f"{title}: {d['change']} at {d['t_start']:g} s", out_dir / name, ycol)
        pngs.append((f"Disturbance {k}", name))


def write_outputs(
    tel: Telemetry,
    scenario: Scenario | None,
    out_dir: Path,
    run_info: dict[str, Any],
    title: str,
    signal: str = "auto",
    with_plots: bool = True,
) -> dict[str, Any]:
    """Writes telemetry.csv, metrics.json, the plots (unless with_plots is False) and report.md; returns the
    metrics object."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_csv(tel, out_dir / "telemetry.csv")
    result = analysis.analyse(tel, scenario, signal=signal)
    result["run"] = run_info
    cols = tel.columns
    pngs: list[tuple[str, str]] = []
    if with_plots:
        _draw(cols, result, title, out_dir, pngs)
    result["plots"] = [p for _, p in pngs]
    write_json(out_dir / "metrics.json", result)
    (out_dir / "report.md").write_text(report_text(result, scenario, run_info, title, pngs))
    return result


def report_text(
    result: dict[str, Any],
    scenario: Scenario | None,
    run_info: dict[str, Any],
    title: str,
    pngs: list[tuple[str, str]],
) -> str:
    L: list[str] = [f"# {title}", ""]
    if scenario is not None:
        L += [
            f"Scenario `{scenario.name}` ({scenario.path}): {scenario.description}",
            "",
            f"- controller: {run_info.get('controller', result.get('controller'))}; plant model: "
            f"{run_info.get('model', scenario.model)}; time: {run_info.get('time_mode', scenario.time_mode)}"
            + (f" x{scenario.scale:g}" if scenario.time_mode == "scaled" else "")
            + f"; period {scenario.period_s:g} s; duration {scenario.duration_s:g} s (controller time)",
            f"- initial levels H1 = {scenario.h1_init_cm:g} cm, H2 = {scenario.h2_init_cm:g} cm; initial setpoint "
            f"{scenario.setpoint_cm:g} cm",
        ]
        if scenario.plant_set or scenario.controller_set:
            L.append(f"- overrides: plant {scenario.plant_set or '{}'}, controller {scenario.controller_set or '{}'}")
        if scenario.timeline:
            L += ["", "| t, s | process | change |", "|---|---|---|"]
            L += [f"| {e.t:g} | {e.process} | {e.key} = {e.value} |" for e in scenario.timeline]
        L += [f"- {n}" for n in scenario.notes]
    else:
        L.append(f"Analysis of a recorded log ({run_info.get('log', '?')}), no scenario given.")
    d = result["definitions"]
    L += [
        "",
        "## Assumptions",
        "",
        f"- Metrics signal: {result['signal_description']}; plant truth "
        + (
            "matched to controller periods by "
            + {"utime": "the processes' own time stamps (utime)", "receive": "receive time"}.get(
                result["log"]["truth_join"], "?"
            )
            + "."
            if result["levels"]["has_truth"]
            else "not in the log (e.g. the real rig): truth columns are empty."
        ),
        f"- Step metrics as MATLAB stepinfo with yinit = mean H2 over the {d['final_window_s']:g} s before the step, "
        f"yfinal = mean H2 over the last {d['final_window_s']:g} s of the step's window; settling band "
        f"{d['settling_threshold']:.0%} of |yfinal - yinit|, rise time "
        f"{d['rise_time_limits'][0]:.0%}-{d['rise_time_limits'][1]:.0%}. Steady-state error = setpoint - yfinal.",
        f"- A window ends at the next step, disturbance, fault or action, or at the end of the run. Disturbance "
        f"recovery: back within +-{d['recovery_band_cm']:g} cm of the setpoint for the rest of the window.",
        "- Control effort = integral of |Qp_cmd - Qp_final| dt over the window (cm^3). Formulas: docs/metrics.md.",
        "",
        "## Steps",
        "",
    ]
    L += steps_table(result["steps"]) if result["steps"] else ["No setpoint step in this run."]
    L += ["", "## Disturbances", ""]
    L += disturbances_table(result["disturbances"]) if result["disturbances"] else ["No load disturbance."]
    st = result["states"]
    lv = result["levels"]
    L += ["", "## States and faults", ""]
    L.append("- transitions: " + ", ".join(f"{x['state']} at {x['t']:.2f} s" for x in st["transitions"]))
    L.append(
        f"- final state {st['final_state']}; SAFE cause {describe_faults(st['safe_cause'])}"
        + (
            f"; first SAFE at {st['first_safe_t']:.2f} s, largest |Qp_cmd| from then on "
            f"{_f(st['max_abs_q_cmd_in_safe_cm3s'], 2, ' cm^3/s')}"
            if st["first_safe_t"] is not None
            else ""
        )
    )
    L.append(f"- fault bits before the first RUN (nodes starting): {describe_faults(st['fault_bits_startup'])}")
    for f in st["fault_first_seen"]:
        L.append(f"- from {f['t']:.2f} s: {f['name']}")
    if st["missing_periods"]:
        L.append(f"- {st['missing_periods']} controller periods are missing from the log (LCM messages lost)")
    L.append(f"- deadline overruns {st['overruns']}; periods where no fuzzy rule fired {st['fuzzy_no_rule_count']}")
    L.append(
        f"- highest levels: H1 {_f(lv['max_h1_cm'], 3, ' cm')}, H2 {_f(lv['max_h2_cm'], 3, ' cm')} (sensors); "
        f"H1 {_f(lv['max_true_h1_cm'], 3, ' cm')}, H2 {_f(lv['max_true_h2_cm'], 3, ' cm')} (truth); spilled "
        f"{_f(lv['spilled1_cm3'], 1, ' cm^3')} / {_f(lv['spilled2_cm3'], 1, ' cm^3')}"
    )
    if run_info.get("problems") or run_info.get("notes"):
        L += ["", "## Problems and notes", ""]
        L += [f"- problem: {p}" for p in run_info.get("problems", [])]
        L += [f"- note: {p}" for p in run_info.get("notes", [])]
    if run_info.get("processes"):
        L += ["", "## Processes", "", "| process | exit status | command |", "|---|---|---|"]
        for p in run_info["processes"]:
            L.append(f"| {p['name']} | {p['exit']} | `{p['command']}` |")
    L += ["", "## Plots", ""] + [f"![{cap}]({name})" for cap, name in pngs]
    files = ["telemetry.csv", "metrics.json"] + [
        x
        for x in (LOG_NAME, BUS_LOG_NAME, "plant.events", "controller.events", "plant.log", "controller.log")
        if run_info.get("files", {}).get(x)
    ]
    L += ["", "## Files", ""] + [f"- [{x}]({x})" for x in files]
    return "\n".join(L) + "\n"
