#!/usr/bin/env python3
"""Plant-model benchmark: the C model (CVODE BDF and Adams) against scipy, on one input.

Input: one hour of plant time, a pseudo-random staircase command 0..300 cm^3/s every 5 s (LCG, seed
given), no disturbances, default Table I plant (tank 1 overflows now and then).

1. The offline path: `tank-plant simulate --stats` on a one-hour CMDS.csv of that staircase, 10 ms
   sample period (360,000 rows of STATES.csv written), once per integrator: wall time of the whole
   process, real-time factor and the CVODE statistics it prints. A second CMDS.csv changes the command
   by 1e-3 cm^3/s at every 10 ms sample, as a controller output does (a CVODE restart per sample).
2. The model API: BUILD/bin/bench-plant-model (the same staircase through tank_model_set_inputs +
   tank_model_advance every sample, no file I/O).
3. scipy.integrate.solve_ivp on the same hybrid ODE (same equations, same regularised square root, same
   overflow modes via terminal events, same tolerances) and the same input, with the ratio of its wall
   time to the C runs, and the level difference between them.

scipy is called once per input segment (5 s; restarted at every overflow event), not once per 10 ms
sample: 360,000 solve_ivp calls would measure Python call overhead, not the integrator. The C figures
are per-sample (stop time at every sample, as the emulator runs it), so the comparison favours scipy.
The level difference is taken at every whole second against the C tight-tolerance reference
(BDF, rtol 1e-11).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

A1 = A2 = 32.0  # cm^2
ALPHA = (14.3, 14.3, 20.0)  # cm^(5/2)/s
TC = 1.0  # s
RIM = (30.0, 30.0)  # cm
H_EPS = 1e-3  # cm
NORMAL, RIM_MODE = 0, 1


def rsqrt(x: float) -> float:
    """The model's regularised signed square root (tank_model.c: rsqrt)."""
    ax = abs(x)
    if ax >= H_EPS:
        return math.copysign(math.sqrt(ax), x)
    return x * (3.0 * H_EPS - ax) / (2.0 * H_EPS * math.sqrt(H_EPS))


def rsqrt_slope(x: float) -> float:
    ax = abs(x)
    if ax >= H_EPS:
        return 0.5 / math.sqrt(ax)
    return (3.0 * H_EPS - 2.0 * ax) / (2.0 * H_EPS * math.sqrt(H_EPS))


def nets(y: np.ndarray) -> tuple[float, float]:
    """Net inflow of each tank, cm^3/s (no disturbances in this benchmark)."""
    h1, h2, qp = y
    q12 = ALPHA[2] * rsqrt(h1 - h2)
    return qp - ALPHA[0] * rsqrt(h1) - q12, q12 - ALPHA[1] * rsqrt(h2)


def staircase(seed: int, n_segments: int) -> list[float]:
    """Same LCG as bench_plant_model.c."""
    s = seed
    out = []
    for _ in range(n_segments):
        s = (s * 1664525 + 1013904223) & 0xFFFFFFFF
        out.append(300.0 * (s >> 8) / 16777216.0)
    return out


@dataclass
class ScipyResult:
    method: str
    wall_s: float
    nfev: int
    njev: int
    events: int
    h1: np.ndarray
    h2: np.ndarray


def run_scipy(method: str, rtol: float, atol: float, hours: float, segment_s: float, seed: int) -> ScipyResult:
    n_seg = int(round(hours * 3600.0 / segment_s))
    qcs = staircase(seed, n_seg)
    n_out = int(round(hours * 3600.0))
    h1_out = np.zeros(n_out + 1)
    h2_out = np.zeros(n_out + 1)
    y = np.array([0.0, 0.0, 0.0])
    modes = [NORMAL, NORMAL]
    atol_v = np.array([atol, atol, atol * A1])
    nfev = njev = events = 0
    qc = 0.0

    def rhs(_t: float, yy: np.ndarray) -> np.ndarray:
        n1, n2 = nets(yy)
        return np.array(
            [0.0 if modes[0] == RIM_MODE else n1 / A1, 0.0 if modes[1] == RIM_MODE else n2 / A2, (qc - yy[2]) / TC]
        )

    def jac(_t: float, yy: np.ndarray) -> np.ndarray:
        h1, h2, _ = yy
        d1 = ALPHA[0] * rsqrt_slope(h1)
        d2 = ALPHA[1] * rsqrt_slope(h2)
        d12 = ALPHA[2] * rsqrt_slope(h1 - h2)
        j = np.zeros((3, 3))
        if modes[0] == NORMAL:
            j[0] = [(-d1 - d12) / A1, d12 / A1, 1.0 / A1]
        if modes[1] == NORMAL:
            j[1] = [d12 / A2, (-d12 - d2) / A2, 0.0]
        j[2, 2] = -1.0 / TC
        return j

    def make_events() -> list:
        evs = []
        for i in range(2):
            if modes[i] == NORMAL:

                def ev(_t: float, yy: np.ndarray, i: int = i) -> float:
                    return yy[i] - RIM[i]

                ev.direction = 1.0
            else:

                def ev(_t: float, yy: np.ndarray, i: int = i) -> float:
                    return nets(yy)[i]

                ev.direction = -1.0
            ev.terminal = True
            evs.append(ev)
        return evs

    def settle() -> None:
        n = nets(y)
        for i in range(2):
            if modes[i] == NORMAL and y[i] >= RIM[i] and n[i] > 0.0:
                modes[i] = RIM_MODE
                y[i] = RIM[i]
            elif modes[i] == RIM_MODE and n[i] < 0.0:
                modes[i] = NORMAL

    h1_out[0], h2_out[0] = y[0], y[1]
    t_start = time.perf_counter()
    for k in range(n_seg):
        qc = qcs[k]
        t, t_seg_end = k * segment_s, (k + 1) * segment_s
        settle()
        while t_seg_end - t > 1e-12:
            whole = np.arange(math.floor(t) + 1, math.floor(t_seg_end) + 1, dtype=float)
            t_eval = np.append(whole[whole < t_seg_end], t_seg_end)
            sol = solve_ivp(
                rhs,
                (t, t_seg_end),
                y,
                method=method,
                rtol=rtol,
                atol=atol_v,
                t_eval=t_eval,
                events=make_events(),
                jac=jac if method in ("BDF", "LSODA", "Radau") else None,
            )
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp {method} failed at t={t}: {sol.message}")
            nfev += sol.nfev
            njev += sol.njev
            ts = np.asarray(sol.t, dtype=float)
            ys = np.asarray(sol.y, dtype=float).reshape(3, ts.size)
            for tt, h1, h2 in zip(ts, ys[0], ys[1], strict=True):
                j = int(round(tt))
                if abs(tt - j) < 1e-9 and 0 <= j <= n_out:
                    h1_out[j], h2_out[j] = min(max(h1, 0.0), RIM[0]), min(max(h2, 0.0), RIM[1])
            if sol.status == 1:  # an event ended the call: switch that tank's mode and restart
                events += 1
                for i in range(2):
                    if len(sol.t_events[i]) > 0:
                        t = float(sol.t_events[i][0])
                        y = np.array(sol.y_events[i][0], dtype=float)
                        if modes[i] == NORMAL:
                            modes[i] = RIM_MODE
                            y[i] = RIM[i]
                        else:
                            modes[i] = NORMAL
                        break
            else:
                if not (ts.size and ts[-1] == t_seg_end):
                    raise RuntimeError("solve_ivp did not reach the segment end")
                t = t_seg_end
                y = ys[:, -1].copy()
    wall = time.perf_counter() - t_start
    return ScipyResult(method, wall, nfev, njev, events, h1_out, h2_out)


def write_cmds(path: Path, hours: float, segment_s: float, seed: int, dither_period_s: float = 0.0) -> int:
    """CMDS.csv of the staircase (header t,q_cmd; the last row's t ends the run). With dither_period_s > 0
    a row every dither_period_s adds +-1e-3 cm^3/s to the step, so the command changes at every sample."""
    t_end = hours * 3600.0
    n_seg = int(round(t_end / segment_s))
    qcs = staircase(seed, n_seg)
    rows = 0
    with path.open("w") as f:
        f.write("t,q_cmd\n")
        if dither_period_s > 0.0:
            n = int(round(t_end / dither_period_s))
            per_seg = int(round(segment_s / dither_period_s))
            for k in range(n):
                q = qcs[min(k // per_seg, n_seg - 1)] + (1e-3 if k % 2 else 0.0)
                f.write(f"{k * dither_period_s:.6f},{q!r}\n")
                rows += 1
        else:
            for k, q in enumerate(qcs):
                f.write(f"{k * segment_s:.6f},{q!r}\n")
                rows += 1
        f.write(f"{t_end:.6f},{qcs[-1]!r}\n")
    return rows + 1


@dataclass
class SimulateResult:
    label: str
    wall_s: float
    stats: dict[str, int]
    h1: np.ndarray  # levels at whole seconds
    h2: np.ndarray


def run_simulate(
    tank_plant: Path,
    cmds: Path,
    states: Path,
    integrator: str,
    rtol: float,
    atol: float,
    period_s: float,
    repeat: int,
    label: str,
) -> SimulateResult:
    """Times `tank-plant simulate` (the whole process: start-up, CSV in, integration, CSV out)."""
    cmd = [
        str(tank_plant),
        "simulate",
        "--input",
        str(cmds),
        "--output",
        str(states),
        "--stats",
        "--period",
        repr(period_s),
        "--set",
        f"model.integrator={integrator}",
        "--set",
        f"model.rtol={rtol!r}",
        "--set",
        f"model.atol={atol!r}",
    ]
    best = math.inf
    stderr = ""
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited {r.returncode}: {r.stderr.strip()}")
        best = min(best, wall)
        stderr = r.stderr
    line = next((ln for ln in stderr.splitlines() if ln.startswith("cvode ")), None)
    if line is None:
        raise RuntimeError(f"tank-plant simulate --stats printed no 'cvode ...' line: {stderr.strip()}")
    stats = {k: int(v) for k, v in (kv.split("=", 1) for kv in line.split()[1:])}
    h1: list[float] = []
    h2: list[float] = []
    with states.open() as f:
        reader = csv.reader(f)
        header = next(reader)
        if header[:4] != ["t", "h1", "h2", "q_pump"]:
            raise RuntimeError(f"{states}: unexpected header {header[:4]}")
        for row in reader:
            t = float(row[0])
            if abs(t - round(t)) < 1e-9:
                h1.append(float(row[1]))
                h2.append(float(row[2]))
    return SimulateResult(label, best, stats, np.array(h1), np.array(h2))


def max_diff(h1a: np.ndarray, h2a: np.ndarray, h1b: np.ndarray, h2b: np.ndarray) -> float:
    m = min(h1a.size, h1b.size)
    return float(max(np.max(np.abs(h1a[:m] - h1b[:m])), np.max(np.abs(h2a[:m] - h2b[:m]))))


def build_dir_default(here: Path) -> Path:
    env = os.environ.get("TANK_BUILD_DIR")
    return Path(env) if env else here.parents[2] / "build"


def read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    h1: list[float] = []
    h2: list[float] = []
    with path.open() as f:
        for row in csv.DictReader(f):
            h1.append(float(row["h1_cm"]))
            h2.append(float(row["h2_cm"]))
    return np.array(h1), np.array(h2)


def parse_c_line(line: str) -> dict[str, str]:
    return dict(kv.split("=", 1) for kv in line.split())


def main() -> int:
    here = Path(__file__).resolve()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--build-dir",
        type=Path,
        default=build_dir_default(here),
        help="CMake build directory holding bin/tank-plant and bin/bench-plant-model "
        "(default: $TANK_BUILD_DIR, else build/ of the repository)",
    )
    ap.add_argument(
        "--bench",
        type=Path,
        default=None,
        help="path of the bench-plant-model executable (default: BUILD_DIR/bin/bench-plant-model)",
    )
    ap.add_argument(
        "--tank-plant",
        type=Path,
        default=None,
        help="path of the tank-plant executable (default: BUILD_DIR/bin/tank-plant)",
    )
    ap.add_argument("--period", type=float, default=0.01, help="sample period of the offline path, s (default 0.01)")
    ap.add_argument("--hours", type=float, default=1.0, help="plant time to simulate, hours (default 1)")
    ap.add_argument("--rtol", type=float, default=1e-8, help="relative tolerance for C and scipy (default 1e-8)")
    ap.add_argument(
        "--atol-cm", type=float, default=1e-10, help="absolute level tolerance, cm, for C and scipy (default 1e-10)"
    )
    ap.add_argument("--seed", type=int, default=42, help="staircase LCG seed (default 42)")
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs per C configuration, the fastest wall time is reported (default 3)"
    )
    ap.add_argument(
        "--methods", default="LSODA,BDF", help="comma-separated solve_ivp methods to run (default LSODA,BDF)"
    )
    ap.add_argument(
        "--workdir", type=Path, default=Path("/tmp"), help="where the C bench writes its trajectory CSVs (default /tmp)"
    )
    args = ap.parse_args()
    bench = args.bench or args.build_dir / "bin" / "bench-plant-model"
    tank_plant = args.tank_plant or args.build_dir / "bin" / "tank-plant"
    for exe, target in ((bench, "bench-plant-model"), (tank_plant, "tank-plant")):
        if not exe.exists():
            print(
                f"run_bench.py: {exe} not found; build the target {target} first "
                f"(cmake --build {args.build_dir} --target {target}) or give --build-dir",
                file=sys.stderr,
            )
            return 2
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    scipy_runs = [run_scipy(m, args.rtol, args.atol_cm, args.hours, 5.0, args.seed) for m in methods]

    # 1. The offline path.
    cmds = args.workdir / "bench_plant_cmds.csv"
    cmds_dither = args.workdir / "bench_plant_cmds_every_sample.csv"
    states = args.workdir / "bench_plant_states.csv"
    n_rows = write_cmds(cmds, args.hours, 5.0, args.seed)
    n_rows_dither = write_cmds(cmds_dither, args.hours, 5.0, args.seed, dither_period_s=args.period)
    sims = [
        run_simulate(
            tank_plant,
            cmds,
            states,
            integ,
            args.rtol,
            args.atol_cm,
            args.period,
            args.repeat,
            f"simulate {integ} (staircase)",
        )
        for integ in ("adams", "bdf")
    ]
    sims += [
        run_simulate(
            tank_plant,
            cmds_dither,
            states,
            integ,
            args.rtol,
            args.atol_cm,
            args.period,
            args.repeat,
            f"simulate {integ} (every-sample)",
        )
        for integ in ("adams", "bdf")
    ]
    plant_s = args.hours * 3600.0
    print(
        f"Offline path: tank-plant simulate, {args.hours:g} h plant time at {args.period * 1e3:g} ms "
        f"({int(round(plant_s / args.period))} samples), rtol {args.rtol:g}, atol {args.atol_cm:g} cm; "
        f"CMDS.csv {n_rows} rows (staircase every 5 s) / {n_rows_dither} rows (every sample)"
    )
    hdr = (
        f"{'run':<36}{'wall s':>8}{'RTF':>7}{'steps':>9}{'RHS':>9}{'Jac':>8}{'ETF':>8}{'NCF':>5}"
        f"{'reinit':>8}{'events':>7}{'max |dH| cm':>13}"
    )
    for r in scipy_runs:
        hdr += f"{'scipy ' + r.method + '/C':>14}"
    print(hdr)
    print("-" * len(hdr))
    for sim in sims:
        st = sim.stats
        events = st["overflow_events"] + st["dry_events"] + st["mode_leave_events"]
        diff = max_diff(sim.h1, sim.h2, scipy_runs[0].h1, scipy_runs[0].h2) if scipy_runs else float("nan")
        line = (
            f"{sim.label:<36}{sim.wall_s:>8.3f}{plant_s / sim.wall_s:>7.0f}{st['steps']:>9}"
            f"{st['rhs_evals']:>9}{st['jac_evals']:>8}{st['err_test_fails']:>8}{st['nonlin_conv_fails']:>5}"
            f"{st['reinits']:>8}{events:>7}{diff:>13.2e}"
        )
        for r in scipy_runs:
            line += f"{r.wall_s / sim.wall_s:>13.2f}x"
        print(line)
    for r in scipy_runs:
        print(
            f"{'scipy solve_ivp ' + r.method + ' (per segment)':<36}{r.wall_s:>8.3f}{plant_s / r.wall_s:>7.0f}"
            f"{'-':>9}{r.nfev:>9}{r.njev:>8}{'-':>8}{'-':>5}{'-':>8}{r.events:>7}"
        )
    print("wall s: whole process (start-up, CSV in, 360,000 STATES.csv rows out), fastest of --repeat runs.")
    print("RTF: plant time / wall time. ETF/NCF: CVODE error test / nonlinear convergence failures; reinit:")
    print("CVodeReInit calls (command steps, events); events: overflow + dry-out + leave events found by roots.")
    print(
        f"max |dH|: largest level difference at whole seconds from scipy {methods[0] if methods else '-'} "
        "(every-sample: mostly the 1e-3 cm^3/s dither, which scipy's input does not have)."
    )
    print("scipy X/C: scipy's wall time / this run's (> 1: C faster). The C runs stop at every 10 ms sample")
    print("(CVodeSetStopTime, as the emulator must) and write every sample; scipy integrates each 5 s segment")
    print("in one call with output at whole seconds, so the ratio favours scipy.")
    print()
    prefix = args.workdir / "bench_plant_model"
    cmd = [
        str(bench),
        "--hours",
        str(args.hours),
        "--rtol",
        str(args.rtol),
        "--atol-cm",
        str(args.atol_cm),
        "--seed",
        str(args.seed),
        "--repeat",
        str(args.repeat),
        "--csv",
        str(prefix),
    ]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    c_runs = [parse_c_line(line) for line in out.splitlines() if line.startswith("integrator=")]
    ref_h1, ref_h2 = read_csv(Path(f"{prefix}_reference.csv"))
    n = ref_h1.size

    print(
        f"Model API: bench-plant-model, {args.hours:g} h plant time, 10 ms samples, staircase 0..300 cm^3/s every 5 s, "
        f"rtol {args.rtol:g}, atol {args.atol_cm:g} cm"
    )
    hdr = (
        f"{'solver':<34}{'wall s':>9}{'RTF':>9}{'steps':>9}{'RHS':>10}{'Jac':>8}{'events':>8}"
        f"{'max |dH| cm':>13}{'wall/C-1s':>11}"
    )
    print(hdr)
    print("-" * len(hdr))
    # Same output grid (whole seconds) and the same restarts (at the 5 s steps) as the scipy calls.
    adams_wall = next(
        (float(r["wall_s"]) for r in c_runs if r["integrator"] == "adams" and r["scenario"] == "1s-samples"),
        float("nan"),
    )
    for r in c_runs:
        label = f"C CVODE {r['integrator']} ({r['scenario']})"
        wall = float(r["wall_s"])
        print(
            f"{label:<34}{wall:>9.3f}{float(r['rtf']):>9.0f}{int(r['steps']):>9}{int(r['rhs']):>10}"
            f"{int(r['jac']):>8}{int(r['overflows']) + int(r['leaves']):>8}{float(r['max_err_cm']):>13.2e}"
            f"{wall / adams_wall:>10.2f}x"
        )
    for res in scipy_runs:
        method = res.method
        m = min(n, res.h1.size)
        diff = max(np.max(np.abs(res.h1[:m] - ref_h1[:m])), np.max(np.abs(res.h2[:m] - ref_h2[:m])))
        label = f"scipy solve_ivp {method} (per segment)"
        print(
            f"{label:<34}{res.wall_s:>9.3f}{args.hours * 3600.0 / res.wall_s:>9.0f}{'-':>9}{res.nfev:>10}"
            f"{res.njev:>8}{res.events:>8}{diff:>13.2e}{res.wall_s / adams_wall:>10.2f}x"
        )
    print("max |dH|: largest level difference at whole seconds from the C reference (BDF, rtol 1e-11) of the")
    print("same input. C: stop time at every sample; staircase and 1s-samples restart CVODE at the 5 s steps,")
    print("every-sample changes the command (1e-3 cm^3/s dither) each 10 ms sample, a restart per sample, as")
    print("under a controller. scipy: one solve_ivp call per 5 s segment (and per overflow event), output at")
    print("whole seconds: compare it with the C 1s-samples rows (wall/C-1s = wall time / C Adams 1s-samples).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
