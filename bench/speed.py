#!/usr/bin/env python3
"""Issue 12 part 3 (speed): every target's figure and ratio, side by side, in one run.

1. SIL: one hour of plant time, paper_step with the fuzzy PID, nonlinear rig, 10 ms, the HIL run's CVODE
   model and tolerances (build/bin/tank-sil as `hil run --sil` calls it, no logs), best of --repeat.
   Target <= 1 s wall.
2. Fuzzy PID step in-process (bench_algorithms steps): sampled (MATLAB's 101 points, the default) and
   exact (DefuzzMode='exact'). Target <= 0.5 us at the selected mode's accuracy.
3. fuzzy-eval on --vectors input vectors, the whole process (start-up, parsing, evaluation, output) of
   `tank-controller fuzzy-eval` (sampled and --exact) against fuzzylite's CLI on the same vectors (its FLL
   import of the same .fis, Centroid 100, `-d` data mode writing an FLD file). Target >= 10x.
4. Plant: `tank-plant simulate` for one hour at 10 ms (the whole process, 360,001 STATES.csv rows) on a
   staircase command that changes every 5 s, and on one that changes every 10 ms, against a Python
   user's per-sample loop (one scipy solve_ivp LSODA call per 10 ms sample, same equations and
   tolerances); the loop runs --python-plant-s of plant time and is scaled to one hour. Target >= 50x on
   the staircase.

With --base-build-dir (a build tree of another checkout, e.g. main before these changes) every C figure
is also measured there and printed next to this build's. Wall times depend on the machine's load; the
CPU time (user + sys of the child) is printed too and the ratios use it where noted, since six helpers
share two cores. Prints figures only; it is not a test.

    .venv/bin/python bench/speed.py [--build-dir build] [--base-build-dir DIR] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE / "sil"))
sys.path.insert(0, str(HERE / "plant"))

import run_bench as plant_bench  # noqa: E402
import sil_speed  # noqa: E402

FIS = REPO / "controller" / "fis" / "fuzzy_pid.fis"


@dataclass
class Timing:
    wall_s: float
    cpu_s: float  # user + sys of the child process


def timed(cmd: list[str], stdin: Path | None = None, stdout: Path | None = None, repeat: int = 1) -> Timing:
    """Best (by CPU time) of repeat runs of cmd; fails loudly if the command fails."""
    best = Timing(math.inf, math.inf)
    for _ in range(max(1, repeat)):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        with (
            open(stdin or os.devnull, "rb") as fin,
            open(stdout or os.devnull, "wb") as fout,
        ):
            r = subprocess.run(cmd, stdin=fin, stdout=fout, stderr=subprocess.PIPE, check=False)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if r.returncode != 0:
            raise SystemExit(f"speed: {' '.join(cmd)} exited {r.returncode}: {r.stderr.decode()[-1500:]}")
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if cpu < best.cpu_s:
            best = Timing(wall, cpu)
    return best


def fmt(t: Timing | None) -> str:
    return "-" if t is None else f"{t.wall_s:8.3f} s wall {t.cpu_s:8.3f} s cpu"


def builds(args: argparse.Namespace) -> list[tuple[str, Path]]:
    out = [("this build", args.build_dir)]
    if args.base_build_dir is not None:
        out.append(("base build", args.base_build_dir))
    return out


def sil_run(cmd: list[str]) -> tuple[int, float, Timing]:
    """periods, plant seconds and (tank-sil's own loop wall time, the child's CPU time) of one run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    periods, plant_s, wall_s = sil_speed.one_run(cmd)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return periods, plant_s, Timing(wall_s, cpu)


def sil_section(args: argparse.Namespace, tmp: Path) -> None:
    print("== 1. SIL: 1 h of plant time, paper_step, fuzzy PID, nonlinear rig, 10 ms (target <= 1 s wall)")
    print("  (best of --repeat by CPU time; on a loaded machine the wall time is mostly waiting for a core)")
    got: dict[str, Timing] = {}
    for label, build in builds(args):
        exe = build / "bin" / "tank-sil"
        if not exe.exists():
            print(f"  {label}: {exe} missing, skipped")
            continue
        cmd = sil_speed.sil_command(build, 3600.0, tmp, logs=False)
        periods, plant_s, best = min((sil_run(cmd) for _ in range(args.repeat)), key=lambda x: x[2].cpu_s)
        got[label] = best
        verdict = "met" if best.wall_s <= sil_speed.TARGET_S_PER_HOUR else "not met"
        print(
            f"  {label:<11} {periods} periods, {best.wall_s:7.3f} s wall, {best.cpu_s:7.3f} s cpu "
            f"({plant_s / best.cpu_s:6.0f} x real time on the cpu, {best.cpu_s / periods * 1e6:.2f} us/period): "
            f"wall {verdict}, cpu {'met' if best.cpu_s <= sil_speed.TARGET_S_PER_HOUR else 'not met'}"
        )
    if len(got) == 2:
        a, b = got["base build"], got["this build"]
        print(f"  base/this: {a.cpu_s / b.cpu_s:5.2f}x cpu, {a.wall_s / b.wall_s:5.2f}x wall")


def key_values(text: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2:
            try:
                out[parts[0]] = float(parts[1])
            except ValueError:
                pass
    return out


def step_section(args: argparse.Namespace) -> None:
    print("\n== 2. fuzzy PID step in-process (target <= 0.5 us at the selected mode's accuracy)")
    print("  step: the bench's step response (E often clamped, 1-2 rules fire); settled: E, CE near 0 (4 rules,")
    print("  most periods of a long run); best: the best chunk of 500 steps (no preemption), mean: all steps")
    got: dict[tuple[str, str, str], float] = {}
    for label, build in builds(args):
        exe = build / "bin" / "bench_algorithms"
        if not exe.exists():
            print(f"  {label}: {exe} missing, skipped")
            continue
        for settled in (0, 1):
            for exact in (0, 1):
                r = subprocess.run(
                    [str(exe), "steps", "--fis", str(FIS), "--n", str(args.steps), "--exact", str(exact)]
                    + ["--settled", str(settled)],
                    capture_output=True,
                    text=True,
                    check=False,
                )
                traj = "settled" if settled else "step"
                if r.returncode != 0:
                    print(f"  {label:<11} {traj}: not available ({r.stderr.strip()[:80]})")
                    continue
                kv = key_values(r.stdout)
                if (exact and kv.get("exact") != 1.0) or (settled and kv.get("settled") != 1.0):
                    continue  # a build without the exact mode or the settled trajectory ignores the option
                mode = "exact  " if exact else "sampled"
                best = kv.get("fuzzy_pid_step_best_ns")
                got[(label, traj, mode)] = best if best is not None else kv["fuzzy_pid_step_ns"]
                best_text = "   -   " if best is None else f"{best / 1000.0:7.3f}"
                print(
                    f"  {label:<11} {traj:<7} {mode} best {best_text} us/step, mean "
                    f"{kv['fuzzy_pid_step_ns'] / 1000.0:7.3f} us/step (PID alone {kv['pid_step_ns']:.1f} ns)"
                )
    for (label, traj, mode), v in got.items():
        base = got.get(("base build", traj, mode))
        if label == "this build" and base is not None:
            print(f"  base/this {traj:<7} {mode}: {base / v:5.2f}x")


def vectors(path_txt: Path, path_fld: Path, n: int) -> None:
    rng = np.random.default_rng(12)
    x = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.1, 0.1, n)])
    np.savetxt(path_txt, x, fmt="%.6f")
    path_fld.write_text("E CE\n" + path_txt.read_text())


def fuzzy_eval_section(args: argparse.Namespace, tmp: Path) -> None:
    print(f"\n== 3. fuzzy-eval on {args.vectors} vectors, whole process (target >= 10x fuzzylite's CLI)")
    txt = tmp / "vectors.txt"
    fld = tmp / "vectors.fld"
    vectors(txt, fld, args.vectors)
    fl_exe = shutil.which(args.fuzzylite)
    fl: Timing | None = None
    if fl_exe is None:
        print("  fuzzylite CLI not found: no ratio")
    else:
        fll = tmp / "engine.fll"
        subprocess.run(
            [fl_exe, "-i", str(FIS), "-if", "fis", "-o", str(fll), "-of", "fll", "-decimals", "12"],
            check=True,
            capture_output=True,
        )
        fl = timed(
            [fl_exe, "-i", str(fll), "-if", "fll", "-o", str(tmp / "fl.fld"), "-of", "fld", "-d", str(fld)],
            repeat=args.repeat,
        )
        print(f"  fuzzylite 6 CLI (Centroid 100)      {fmt(fl)}")
    for label, build in builds(args):
        exe = build / "bin" / "tank-controller"
        for extra in ([], ["--exact"]):
            cmd = [str(exe), "fuzzy-eval", "--fis", str(FIS), *extra]
            if extra and label == "base build":
                probe = subprocess.run([*cmd, "--help"], capture_output=True, text=True, check=False)
                if "--exact" not in probe.stdout:
                    continue
            t = timed(cmd, stdin=txt, stdout=tmp / "ours.txt", repeat=args.repeat)
            mode = "exact" if extra else "sampled 101"
            ratio = (
                ""
                if fl is None
                else f"  fuzzylite/ours: {fl.cpu_s / t.cpu_s:5.1f}x cpu, {fl.wall_s / t.wall_s:5.1f}x wall"
            )
            print(f"  {label:<11} fuzzy-eval {mode:<12} {fmt(t)}{ratio}")


def python_loop(cmds: Path, plant_s: float, period_s: float) -> Timing:
    """Wall time of the per-sample solve_ivp loop over the first plant_s seconds of cmds (same equations as
    the C model in its normal mode, rtol 1e-8, atol 1e-10 cm as the emulator)."""
    from scipy.integrate import solve_ivp

    rows = [tuple(float(v) for v in line.split(",")) for line in cmds.read_text().splitlines()[1:]]
    qc = rows[0][1]
    nxt = 1

    def rhs(_t: float, yy: np.ndarray) -> np.ndarray:
        n1, n2 = plant_bench.nets(yy)
        return np.array([n1 / plant_bench.A1, n2 / plant_bench.A2, (qc - yy[2]) / plant_bench.TC])

    y = np.array([0.0, 0.0, 0.0])
    n = int(round(plant_s / period_s))
    t0 = time.perf_counter()
    c0 = time.process_time()
    for k in range(n):
        t = k * period_s
        while nxt < len(rows) and rows[nxt][0] <= t + 1e-12:
            qc = rows[nxt][1]
            nxt += 1
        sol = solve_ivp(rhs, (t, t + period_s), y, method="LSODA", rtol=1e-8, atol=1e-10)
        y = np.minimum(sol.y[:, -1], [plant_bench.RIM[0], plant_bench.RIM[1], math.inf])
    return Timing(time.perf_counter() - t0, time.process_time() - c0)


def plant_section(args: argparse.Namespace, tmp: Path) -> None:
    print("\n== 4. plant: tank-plant simulate, 1 h at 10 ms, whole process (target >= 50x the Python loop)")
    stair = tmp / "cmds_staircase.csv"
    every = tmp / "cmds_every_sample.csv"
    plant_bench.write_cmds(stair, 1.0, 5.0, 42)
    plant_bench.write_cmds(every, 1.0, 5.0, 42, dither_period_s=0.01)
    scale = 3600.0 / args.python_plant_s
    py = python_loop(stair, args.python_plant_s, 0.01)
    py = Timing(py.wall_s * scale, py.cpu_s * scale)
    print(
        f"  Python per-sample solve_ivp loop (LSODA): {fmt(py)} for 1 h "
        f"(measured over {args.python_plant_s:g} s of plant time, scaled)"
    )
    for label, build in builds(args):
        exe = build / "bin" / "tank-plant"
        for name, cmds in (("input every 5 s ", stair), ("input every 10 ms", every)):
            t = timed(
                [str(exe), "simulate", "--input", str(cmds), "--output", str(tmp / "states.csv")],
                repeat=args.repeat,
            )
            print(
                f"  {label:<11} simulate, {name} {fmt(t)}  Python/C: {py.wall_s / t.wall_s:6.1f}x wall, "
                f"{py.cpu_s / t.cpu_s:6.1f}x cpu"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", type=Path, default=REPO / "build", help="build tree to measure (default build/)")
    ap.add_argument("--base-build-dir", type=Path, default=None, help="a second build tree measured side by side")
    ap.add_argument("--repeat", type=int, default=3, help="runs per C case; the best is reported")
    ap.add_argument("--vectors", type=int, default=200000, help="input vectors for the fuzzy-eval comparison")
    ap.add_argument("--steps", type=int, default=2000000, help="PID steps of bench_algorithms (fuzzy: a tenth)")
    ap.add_argument("--fuzzylite", default="fuzzylite", help="fuzzylite CLI executable")
    ap.add_argument(
        "--python-plant-s", type=float, default=120.0, help="plant seconds the Python loop runs (scaled to 1 h)"
    )
    ap.add_argument(
        "--only", default="sil,step,eval,plant", help="comma-separated sections to run: sil, step, eval, plant"
    )
    args = ap.parse_args()
    sections: dict[str, Callable[[argparse.Namespace, Path], None]] = {
        "sil": sil_section,
        "step": lambda a, _t: step_section(a),
        "eval": fuzzy_eval_section,
        "plant": plant_section,
    }
    print(f"speed benchmark: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="speed_") as d:
        for name in args.only.split(","):
            if name not in sections:
                print(f"speed: unknown section '{name}', allowed sil, step, eval, plant", file=sys.stderr)
                return 2
            sections[name](args, Path(d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
