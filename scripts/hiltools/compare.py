"""``hil compare``: PID and fuzzy PID on the same scenario, beside the paper's Table III and Fig. 9/10.

The sentences under the table are generated from the numbers; where the paper's own figures cannot be reproduced
from its stated model, they cite the recomputed figures of docs/paper.md (section 7).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import plots, report, runner
from .scenario import Scenario
from .telemetry import read_csv

LABEL = {"pid": "PID", "fuzzy": "fuzzy PID"}
# The paper's Table III (results): overshoot %, rise time s, settling time s, steady-state error.
PAPER = {
    "pid": {"overshoot_pct": 28.0, "rise_time_s": 3.72, "settling_time_s": 24.9, "steady_state_error": 0.0},
    "fuzzy": {"overshoot_pct": 0.0, "rise_time_s": 9.95, "settling_time_s": 16.0, "steady_state_error": 0.0},
}
# The comparison is the paper's: its two controllers (the controller has more algorithms, e.g. scheduled_pid).
ALGORITHMS = tuple(PAPER)
# docs/paper.md section 7: the paper's PID (Kp 83.5, Ki 14.5, Kd 120, parallel) on its eq. (26), unit step.
NOTES_PID = {
    "no_lag": {"overshoot_pct": 35.1, "rise_time_s": 5.0, "settling_time_s": 45.2},
    "lag": {"overshoot_pct": 51.5, "rise_time_s": 4.6, "settling_time_s": 69.0},
}
# docs/paper.md section 7: Table II's PID recomputed on the paper's linear plant as printed (0.045) and with the
# consistent numerator K1 K21 = 0.1251, each with and without the pump lag of eq. (25) (continuous time, ideal
# derivative on the error, no output limit, unit step).
CONSISTENT_NUM = 0.1251
RECOMPUTED_PID = {
    ("0.045", "lag"): {"overshoot_pct": 51.5, "rise_time_s": 4.59, "settling_time_s": 69.2},
    ("0.045", "no_lag"): {"overshoot_pct": 35.1, "rise_time_s": 5.01, "settling_time_s": 45.2},
    ("0.1251", "lag"): {"overshoot_pct": 53.7, "rise_time_s": 2.47, "settling_time_s": 32.8},
    ("0.1251", "no_lag"): {"overshoot_pct": 27.8, "rise_time_s": 2.72, "settling_time_s": 19.9},
}
# The pump lag counts as off below this time constant (a tenth of the 10 ms control period and less).
NO_LAG_TC_S = 0.002
# Ziegler-Nichols figures on the consistent plant with the lag: the paper's (Table II), the P-only loop of the
# linear model (docs/paper.md section 7) and our relay autotuner's (docs/autotune.md: over CAN with the default
# hysteresis 0.1 cm, and in-process with 0.01 cm; measured there, not rerun by hil compare).
ZN_CONSISTENT = (
    ("paper (Table II)", 142.0, 11.5),
    ("P-only ultimate point of the linear model (docs/paper.md)", 142.9, 11.29),
    ("relay autotuner, hysteresis 0.01 cm (docs/autotune.md)", 126.47, 11.987),
    ("relay autotuner over CAN, default hysteresis 0.1 cm (docs/autotune.md)", 94.94, 13.81),
)


def linear_variant(scenario: Scenario) -> tuple[str, str] | None:
    """(numerator, "lag" | "no_lag") of a linear-plant scenario, the key of RECOMPUTED_PID; None otherwise."""
    if scenario.model != "linear":
        return None
    try:
        num = float(scenario.plant_set.get("linear.num", "0.045"))
        tc = float(scenario.plant_set.get("model.tc", "1.0"))
    except ValueError:
        return None
    name = "0.1251" if math.isclose(num, CONSISTENT_NUM, rel_tol=1e-3) else "0.045" if math.isclose(num, 0.045) else ""
    if not name:
        return None
    return name, "no_lag" if tc < NO_LAG_TC_S else "lag"


METRICS = (
    ("overshoot_pct", "Overshoot", "%", 1),
    ("rise_time_s", "Rise time (10-90 %)", "s", 2),
    ("settling_time_s", "Settling time (2 %)", "s", 1),
    ("steady_state_error", "S-S error", "cm", 4),
)
SSE_ZERO_CM = 0.01


def _fmt(x: float | None, digits: int) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _close(ours: float, paper: float, rel: float = 0.15, abs_tol: float = 0.5) -> bool:
    return abs(ours - paper) <= max(rel * abs(paper), abs_tol)


def sentence(alg: str, key: str, ours: float | None, model: str, variant: tuple[str, str] | None = None) -> str:
    """One sentence on the difference between our figure and the paper's, for alg and metric key; variant (of a
    linear plant with the consistent numerator) adds the recomputed figure of Table II's PID on that plant."""
    paper = PAPER[alg][key]
    name = dict((k, n) for k, n, _, _ in METRICS)[key].lower()
    who = LABEL[alg]
    if ours is None:
        if key == "settling_time_s":
            return (
                f"{who}: did not settle within the 2 % band before the next event (paper: {paper:g} s); a longer "
                "window in the scenario's timeline would measure it."
            )
        return f"{who}: {name} not measured in this run (paper: {paper:g})."
    if key == "steady_state_error":
        if abs(ours) < SSE_ZERO_CM:
            return (
                f"{who}: steady-state error {ours:+.4f} cm, zero within {SSE_ZERO_CM} cm, as in the paper "
                "(integral action)."
            )
        return (
            f"{who}: steady-state error {ours:+.4f} cm where the paper reports 0: the step's window ended before "
            "the integral action removed it, or the level is held by a limit (pump saturation, interlock)."
        )
    unit = "%" if key == "overshoot_pct" else "s"
    rel = "close to" if _close(ours, paper) else ("above" if ours > paper else "below")
    s = f"{who}: {name} {ours:.2f} {unit}, {rel} the paper's {paper:g} {unit}"
    if alg == "pid" and variant is not None and variant[0] == "0.1251":
        ref = RECOMPUTED_PID[variant][key]
        close = "close to" if _close(ours, ref) else "not close to"
        lagtext = "with the Tc = 1 s pump lag" if variant[1] == "lag" else "without the pump lag"
        return (
            s + f"; docs/paper.md recomputes {ref:g} {unit} for Table II's PID on this plant (consistent numerator "
            f"0.1251, {lagtext}, unit step, no pump limit), and ours is {close} it."
        )
    if alg == "pid":
        lag, nolag = NOTES_PID["lag"][key], NOTES_PID["no_lag"][key]
        s += (
            f"; NOTES.md recomputes {nolag:g} {unit} (eq. (26) alone) and {lag:g} {unit} (with the Tc = 1 s lag of "
            "eq. (25)) for the paper's own gains"
        )
        if model == "linear":
            close = "close to" if _close(ours, lag) else "not close to"
            s += f", and ours on that linear plant with the lag is {close} {lag:g} {unit}"
    return s + "."


def pid_note(model: str) -> str:
    return (
        "The paper's PID figures do not follow from its stated plant and gains (NOTES.md); the step size and the "
        "0..300 cm^3/s pump limit change them (a 5 cm step with the flow limited gives 28.9 %, 6.2 s, 47 s), and "
        "so do our derivative filter (pid.filter_n) and anti-windup"
        + (
            ", and on the nonlinear plant its operating point: H1 = 13.60 cm at H2 = 9 cm, not the H1 = 22 cm "
            "behind eq. (26)'s coefficients, so the loop gain differs from eq. (26)'s."
            if model == "nonlinear"
            else "."
        )
    )


def fuzzy_note(rows: list[dict[str, Any]]) -> str:
    by = {r["controller"]: r for r in rows}
    claims = []
    os_ = by["fuzzy"]["overshoot_pct_ours"]
    if os_ is not None:
        claims.append(f"no overshoot ({'yes' if os_ <= 1.0 else 'no'}: {os_:.2f} %)")
    rf, rp = by["fuzzy"]["rise_time_s_ours"], by["pid"]["rise_time_s_ours"]
    if rf is not None and rp is not None:
        claims.append(f"a slower rise than the PID ({'yes' if rf > rp else 'no'}: {rf:.2f} s vs {rp:.2f} s)")
    sf, sp = by["fuzzy"]["settling_time_s_ours"], by["pid"]["settling_time_s_ours"]
    if sf is not None and sp is not None:
        claims.append(f"a shorter settling time than the PID ({'yes' if sf < sp else 'no'}: {sf:.1f} s vs {sp:.1f} s)")
    return (
        "The paper gives no universes of discourse, scaling gains or output ranges for its fuzzy PID (NOTES.md); "
        "ours (docs/controller.md) is our own design around the paper's 25 rules, so only its qualitative claims "
        "can be checked: " + "; ".join(claims) + "."
    )


def _first_step(m: dict[str, Any]) -> dict[str, Any] | None:
    steps: list[dict[str, Any]] = m.get("steps", [])
    for s in steps:
        if "error" not in s:
            return s
    return None


def table_rows(metrics: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for alg in ALGORITHMS:
        step = _first_step(metrics[alg]) if alg in metrics else None
        row: dict[str, Any] = {"controller": alg}
        for key, _, _, _ in METRICS:
            row[f"{key}_paper"] = PAPER[alg][key]
            row[f"{key}_ours"] = None if step is None else step.get(key)
        row["step"] = None if step is None else f"{step['setpoint_from']:g} -> {step['setpoint_to']:g} cm"
        rows.append(row)
    return rows


def _min_ki(cols: dict[str, Any] | None, t0: float, t1: float) -> float | None:
    if cols is None:
        return None
    sel = (cols["t"] >= t0) & (cols["t"] < t1)
    return float(cols["ki"][sel].min()) if sel.any() else None


def disturbance_sentences(metrics: dict[str, dict[str, Any]], cols: dict[str, Any] | None = None) -> list[str]:
    out = []
    for alg in ALGORITHMS:
        for d in metrics.get(alg, {}).get("disturbances", []):
            if "error" in d:
                continue
            paper = "returned to the setpoint" if alg == "pid" else "did not return to the setpoint"
            if not d.get("effect", True):
                out.append(
                    f"{LABEL[alg]}, {d['change']} at {d['t_start']:g} s: no measurable effect on H2 (peak "
                    f"{d['peak_deviation_cm']:+.3f} cm, inside the +-{d['recovery_band_cm']:g} cm band), so "
                    "nothing to compare with Fig. 10: check that the plant model applies this change "
                    "(docs/plant_model.md)."
                )
                continue
            ours = (
                f"recovered within +-{d['recovery_band_cm']:g} cm after {d['recovery_time_s']:.2f} s"
                if d["recovered"]
                else f"did not get back within +-{d['recovery_band_cm']:g} cm"
            )
            agree = d["recovered"] == (alg == "pid")
            why = ""
            ki = _min_ki((cols or {}).get(alg), d["t_start"], d["t_end"])
            if alg == "fuzzy" and d["recovered"] and ki is not None and ki > 0:
                why = (
                    f" Our fuzzy PID kept Ki >= {ki:.3g} throughout (the scheduled Ki has a floor, fuzzy.ki_min in "
                    "docs/config-controller.md), so its integral term removes a constant load; a fuzzy PID whose "
                    "integral action vanishes near zero error keeps an offset, as the paper's Fig. 10 shows."
                )
            out.append(
                f"{LABEL[alg]}, {d['change']} at {d['t_start']:g} s: peak deviation "
                f"{d['peak_deviation_cm']:+.3f} cm, {ours}; the paper's {LABEL[alg]} {paper} (Fig. 10)"
                f"{': same' if agree else ': different'}.{why}"
            )
    return out


def compare_text(
    name: str, scenario: Scenario, metrics: dict[str, dict[str, Any]], png: str, cols: dict[str, Any] | None = None
) -> list[str]:
    L = [
        f"## {name}",
        "",
        f"{scenario.description}",
        "",
        f"Plant model: {scenario.model}; time: {scenario.time_mode}.",
        "",
    ]
    rows = table_rows(metrics)
    if any(r["step"] for r in rows):
        L += [
            "Table III of the paper beside ours (first setpoint step of the run: "
            + ", ".join(f"{LABEL[r['controller']]} {r['step']}" for r in rows if r["step"])
            + "):",
            "",
        ]
        L += [
            "| Controller | " + " | ".join(f"{n} paper | ours" for _, n, _, _ in METRICS) + " |",
            "|---|" + "---|---|" * len(METRICS),
        ]
        for r in rows:
            cells = []
            for key, _, unit, digits in METRICS:
                paper = r[f"{key}_paper"]
                cells.append(f"{paper:g} {unit}")
                ours = r[f"{key}_ours"]
                cells.append(
                    "not settled"
                    if ours is None and key == "settling_time_s" and r["step"]
                    else f"{_fmt(ours, digits)} {unit}"
                )
            L.append(f"| {LABEL[r['controller']]} | " + " | ".join(cells) + " |")
        L.append("")
        for r in rows:
            if not r["step"]:
                continue
            for key, _, _, _ in METRICS:
                L.append(
                    "- " + sentence(r["controller"], key, r[f"{key}_ours"], scenario.model, linear_variant(scenario))
                )
        L.append("")
        if all(r["step"] for r in rows):
            L += [pid_note(scenario.model), "", fuzzy_note(rows), ""]
    dist = disturbance_sentences(metrics, cols)
    if dist:
        L += ["Load disturbances:", ""] + [f"- {x}" for x in dist] + [""]
        L += ["| Controller | change | t, s | peak deviation, cm | recovery time, s |", "|---|---|---|---|---|"]
        for alg in ALGORITHMS:
            for d in metrics.get(alg, {}).get("disturbances", []):
                if "error" in d:
                    continue
                rec = _fmt(d["recovery_time_s"], 2) if d["recovered"] else "not recovered"
                L.append(f"| {LABEL[alg]} | {d['change']} | {d['t_start']:g} | {d['peak_deviation_cm']:+.3f} | {rec} |")
        L.append("")
    L += [f"![PID vs fuzzy PID, {name}]({png})", ""]
    for alg in ALGORITHMS:
        L.append(f"- {LABEL[alg]} run: [{name}/{alg}/report.md]({name}/{alg}/report.md)")
    L.append("")
    return L


def print_table(name: str, metrics: dict[str, dict[str, Any]]) -> None:
    rows = table_rows(metrics)
    if not any(r["step"] for r in rows):
        return
    print(f"\n{name}: first step, paper (Table III) | ours")
    print(f"{'controller':<11}" + "".join(f"{n:>28}" for _, n, _, _ in METRICS))
    for r in rows:
        cells = []
        for key, _, unit, digits in METRICS:
            cells.append(f"{r[f'{key}_paper']:g} | {_fmt(r[f'{key}_ours'], digits)} {unit}")
        print(f"{LABEL[r['controller']]:<11}" + "".join(f"{c:>28}" for c in cells))


@dataclass
class Job:
    """One run of a comparison: a scenario (its algorithm set) into its own folder."""

    scenario: Scenario
    run_dir: Path

    @property
    def label(self) -> str:
        return f"{self.scenario.name} {self.scenario.algorithm}"


def jobs_for(scenarios: list[Scenario], out: Path) -> list[Job]:
    return [Job(sc.with_overrides(algorithm=alg), out / sc.name / alg) for sc in scenarios for alg in ALGORITHMS]


def default_jobs() -> int:
    """The CPUs this process may use, at most 4 (each concurrent run is one sandbox with one CPU)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, 4))


def run_serial(jobs: list[Job], base: runner.RunOptions) -> dict[str, int]:
    """Runs the jobs one after another in this process (natively, or inside one sandbox); label -> exit status.

    Stops at the first interrupted run (its data is kept and analysed by runner.run)."""
    status: dict[str, int] = {}
    for job in jobs:
        opts = dataclasses.replace(base, scenario=job.scenario, out_dir=job.run_dir)
        status[job.label] = runner.run(opts)
        if status[job.label] == runner.EXIT_INTERRUPTED:
            break
    return status


POLL_S = 0.2


@dataclass
class _Slots:
    """The runs of run_parallel: the jobs still to start (longest first) and the processes running.

    One lock orders the starts (so they go in the jobs' order whichever worker thread is free first) against the
    stop, so that no run starts after the stop has been passed on."""

    pending: list[Job]
    start: Callable[[Job], subprocess.Popen[bytes]]
    lock: threading.Lock = field(default_factory=threading.Lock)
    running: list[subprocess.Popen[bytes]] = field(default_factory=list)
    stopping: bool = False

    def run_next(self) -> tuple[Job, int, float, float] | None:
        """In a worker thread: starts the next job and waits for it; (job, exit status, start, end) in monotonic
        seconds, or None when the comparison stopped before it started."""
        with self.lock:
            if self.stopping or not self.pending:
                return None
            job = self.pending.pop(0)
            started = time.monotonic()
            proc = self.start(job)
            self.running.append(proc)
        rc = proc.wait()
        with self.lock:
            self.running.remove(proc)
        return job, rc, started, time.monotonic()

    def stop(self) -> None:
        """Starts no further run and passes SIGINT to the running ones (again on each call)."""
        with self.lock:
            self.stopping = True
            for proc in self.running:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)


def run_parallel(
    jobs: list[Job], n: int, start: Callable[[Job], subprocess.Popen[bytes]], stop_file: Path | None = None
) -> dict[str, int]:
    """Runs up to n jobs at once, each a process from start(job) (a ``hil run`` in a sandbox of its own).

    The longest runs start first, so the last ones to finish are short. One line on stderr per finished run.
    SIGINT/SIGTERM (or stop_file appearing) start no further run and pass SIGINT to the running ones, which
    stop, keep and analyse what they recorded; a second signal is passed on too (their sandboxes stop at once).
    Returns label -> exit status for the runs that were started."""
    slots = _Slots(sorted(jobs, key=lambda j: -j.scenario.duration_s), start)
    status: dict[str, int] = {}
    signals = 0
    forwarded = 0
    total = len(jobs)
    t0 = time.monotonic()

    def on_signal(signum: int, frame: Any) -> None:
        nonlocal signals
        signals += 1

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    # Threads: each worker only starts a process and waits for it. The main thread keeps the signals (Python runs
    # handlers there) and the stop file, so it waits for the runs with a timeout.
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=max(1, n), thread_name_prefix="hil-run")
    try:
        waiting = {pool.submit(slots.run_next) for _ in jobs}
        while waiting:
            done, waiting = concurrent.futures.wait(
                waiting, timeout=POLL_S, return_when=concurrent.futures.FIRST_COMPLETED
            )
            # start(job) failing (e.g. no sandbox) ends the comparison; runs that ended together: in their order.
            results = sorted((r for r in (f.result() for f in done) if r is not None), key=lambda r: r[3])
            for job, rc, started, ended in results:
                status[job.label] = rc
                what = {runner.EXIT_OK: "ok", runner.EXIT_INTERRUPTED: "interrupted"}.get(rc, f"exit status {rc}")
                print(
                    f"hil: [{len(status)}/{total}] {job.label}: {what}, {ended - started:.1f} s "
                    f"(total {time.monotonic() - t0:.1f} s); {job.run_dir}",
                    file=sys.stderr,
                    flush=True,
                )
                if rc not in (runner.EXIT_OK, runner.EXIT_INTERRUPTED):
                    log = job.run_dir / RUN_LOG_NAME
                    tail = (
                        log.read_text(errors="replace").splitlines()[-runner.LOG_TAIL_LINES :] if log.exists() else []
                    )
                    print("\n".join("  | " + x for x in tail), file=sys.stderr, flush=True)
            if (signals > 0 or (stop_file is not None and stop_file.exists())) and forwarded < max(signals, 1):
                forwarded += 1
                slots.stop()
    except BaseException:
        slots.stop()  # whatever ends the comparison early ends its runs too
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return status


# The output of each concurrent ``hil run`` (its own lines would interleave on the terminal).
RUN_LOG_NAME = "hil.log"


def summarise(status: dict[str, int]) -> int:
    if any(rc == runner.EXIT_INTERRUPTED for rc in status.values()):
        return runner.EXIT_INTERRUPTED
    if any(rc != runner.EXIT_OK for rc in status.values()):
        return runner.EXIT_FAILED
    return runner.EXIT_OK


def compare(
    scenarios: list[Scenario],
    out: Path,
    base: runner.RunOptions,
    jobs: int = 1,
    start: Callable[[Job], subprocess.Popen[bytes]] | None = None,
) -> int:
    """Runs each scenario with both controllers into out/<scenario>/<algorithm>/ and writes compare.md/.json.

    Without start, the runs go one after another in this process; with it, up to jobs at once, each the process
    start(job) returns (run_parallel). An interrupted comparison writes no compare.md (the runs' folders stay)."""
    out.mkdir(parents=True, exist_ok=True)
    todo = jobs_for(scenarios, out)
    status = run_serial(todo, base) if start is None else run_parallel(todo, jobs, start, base.stop_file)
    rc = summarise(status)
    if rc == runner.EXIT_INTERRUPTED:
        return rc
    aggregate(scenarios, out)
    return rc


def aggregate(scenarios: list[Scenario], out: Path) -> None:
    """compare.md, compare.json and the overlay plots from the run folders out/<scenario>/<algorithm>/."""
    doc = [
        "# PID vs fuzzy PID",
        "",
        "Each scenario run with both controllers (scripts/hil compare); the paper's figures are its Table III "
        "(results) and Fig. 9/10. Metric definitions: docs/metrics.md; conditions: docs/experiments.md.",
        "",
    ]
    summary: dict[str, Any] = {}
    table3: list[tuple[Scenario, list[dict[str, Any]]]] = []
    for sc in scenarios:
        metrics: dict[str, dict[str, Any]] = {}
        cols = {}
        for alg in ALGORITHMS:
            run_dir = out / sc.name / alg
            mpath = run_dir / "metrics.json"
            if mpath.exists():
                metrics[alg] = json.loads(mpath.read_text())
                cols[alg] = read_csv(run_dir / "telemetry.csv")
        if len(cols) < 2:
            doc += [f"## {sc.name}", "", "Not compared: a run produced no telemetry (see its folder).", ""]
            summary[sc.name] = {"error": "a run produced no telemetry"}
            continue
        png = f"{sc.name}_compare.png"
        plots.compare_overlay(cols, f"{sc.name}: PID (blue dotted) vs fuzzy PID (red), {sc.model} plant", out / png)
        doc += compare_text(sc.name, sc, metrics, png, cols)
        summary[sc.name] = {
            "model": sc.model,
            "table": table_rows(metrics),
            "steps": {alg: metrics[alg]["steps"] for alg in metrics},
            "disturbances": {alg: metrics[alg]["disturbances"] for alg in metrics},
            "plot": png,
        }
        print_table(sc.name, metrics)
        if any(r["step"] for r in summary[sc.name]["table"]):
            table3.append((sc, summary[sc.name]["table"]))
    if table3:
        lines = table3_lines(table3)
        doc += lines + [""]
        print("\n" + "\n".join(lines))
    if any(linear_variant(sc) == ("0.1251", "lag") for sc, _ in table3):
        zn = zn_lines()
        doc += zn + [""]
        print("\n" + "\n".join(zn))
    (out / "compare.md").write_text("\n".join(doc))
    report.write_json(
        out / "compare.json",
        {
            "paper": PAPER,
            "notes_pid_recomputed": NOTES_PID,
            "pid_recomputed": {f"{k[0]}_{k[1]}": v for k, v in RECOMPUTED_PID.items()},
            "scenarios": summary,
        },
    )
    print(f"\nhil: comparison in {out / 'compare.md'}")


def plant_text(sc: Scenario) -> str:
    v = linear_variant(sc)
    if sc.model != "linear":
        return f"{sc.model} rig"
    if v is None:
        return "linear, other numerator"
    return f"linear eq. (26), num {v[0]}, {'pump lag' if v[1] == 'lag' else 'no pump lag'}"


def table3_lines(entries: list[tuple[Scenario, list[dict[str, Any]]]]) -> list[str]:
    """The paper's Table III beside ours, one row per scenario and controller: paper / Table II's PID recomputed on
    that linear plant (docs/paper.md section 7, where it applies) / ours."""
    L = [
        "Table III, paper / recomputed on that plant (docs/paper.md; PID on a linear plant only) / ours:",
        "",
        "| Scenario | Plant | Controller | Overshoot % | Rise 10-90 % (s) | Settling 2 % (s) |",
        "|---|---|---|---|---|---|",
    ]
    for sc, rows in entries:
        v = linear_variant(sc)
        for r in rows:
            if not r["step"]:
                continue
            ref = RECOMPUTED_PID.get(v) if v is not None and r["controller"] == "pid" else None
            cells = []
            for key, _, _, digits in METRICS[:3]:
                rec = "-" if ref is None else f"{ref[key]:g}"
                ours = r[f"{key}_ours"]
                shown = "not settled" if ours is None and key == "settling_time_s" else _fmt(ours, digits)
                cells.append(f"{r[f'{key}_paper']:g} / {rec} / {shown}")
            L.append(f"| {sc.name} | {plant_text(sc)} | {LABEL[r['controller']]} | " + " | ".join(cells) + " |")
    return L


def zn_lines() -> list[str]:
    """Ziegler-Nichols figures on the consistent plant with the lag (ZN_CONSISTENT) and the classic ZN PID gains
    (Kp = 0.6 Ku, Ti = Tu/2, Td = Tu/8, parallel form) from each; the paper's own row is its Table II."""
    L = [
        "Ultimate gain and period on the consistent plant with the pump lag, and Ziegler-Nichols PID gains:",
        "",
        "| source | Ku | Tu (s) | Kp | Ki | Kd |",
        "|---|---|---|---|---|---|",
    ]
    for name, ku, tu in ZN_CONSISTENT:
        if name.startswith("paper"):
            gains = "83.5 | 14.5 | 120 (Table II: Kp = Ku/1.7)"
        else:
            kp = 0.6 * ku
            gains = f"{kp:.1f} | {kp / (tu / 2):.2f} | {kp * tu / 8:.1f}"
        L.append(f"| {name} | {ku:g} | {tu:g} | {gains} |")
    L += [
        "",
        "The relay test measures the relay's own point (phase -180 deg + asin(eps/a), not -180 deg): with a "
        "hysteresis small against the amplitude it approaches the ultimate point (docs/autotune.md).",
    ]
    return L
