#!/usr/bin/env python3
"""Wall time of SIL runs of paper_step with the fuzzy PID: 60 s and 3600 s of plant time, one core.

The issue's target: one hour of plant time (fuzzy PID, nonlinear rig, 10 ms period, the HIL run's CVODE model
and tolerances) in <= 1 s of wall time. Each case runs build/bin/tank-sil with the command line ``hil run
--sil`` gives it (hiltools.sil.command), without outputs (the loop alone) and with the LCM and bus logs
(what ``hil run --sil`` writes), best of --repeat runs; the figures are tank-sil's own wall-clock line.

    .venv/bin/python bench/sil/sil_speed.py [--build-dir build] [--repeat 3] [--perf]

--perf records the 3600 s run under ``perf record`` (if installed) and prints the top functions.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))

from hiltools import scenario as scenario_mod  # noqa: E402
from hiltools import sil  # noqa: E402

TARGET_S_PER_HOUR = 1.0
_DONE = re.compile(r"tank-sil: done: periods=(\d+) plant_s=([\d.]+) wall_s=([\d.]+)")


def sil_command(build: Path, duration_s: float, out: Path, logs: bool) -> list[str]:
    s = scenario_mod.load("paper_step").with_overrides(algorithm="fuzzy")
    s = dataclasses.replace(s, duration_s=duration_s)
    events = out / "controller.events"
    events.write_text(s.events_file_text("controller"))
    cmd = sil.command(build / "bin" / "tank-sil", s, out, {"plant": None, "controller": events})
    if not logs:
        i = cmd.index("--lcm-log")
        cmd = cmd[:i] + cmd[i + 4 :]  # drop --lcm-log FILE --bus-log FILE
    return cmd + ["--quiet"]


def one_run(cmd: list[str]) -> tuple[int, float, float]:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    m = _DONE.search(r.stderr)
    if r.returncode != 0 or m is None:
        raise SystemExit(f"sil_speed: {' '.join(cmd)} failed (exit {r.returncode}):\n{r.stderr[-2000:]}")
    return int(m.group(1)), float(m.group(2)), float(m.group(3))


def perf_report(cmd: list[str], out: Path) -> None:
    if shutil.which("perf") is None:
        print("sil_speed: perf not installed: no profile")
        return
    data = out / "perf.data"
    rec = subprocess.run(["perf", "record", "-g", "-o", str(data), "--", *cmd], capture_output=True, text=True)
    if rec.returncode != 0:
        print(f"sil_speed: perf record failed: {rec.stderr.strip()[-300:]}")
        return
    rep = subprocess.run(
        ["perf", "report", "-i", str(data), "--no-children", "--stdio", "--percent-limit", "1.5", "--sort", "dso,sym"],
        capture_output=True,
        text=True,
    )
    lines = [x for x in rep.stdout.splitlines() if re.match(r"^\s+\d+\.\d+%", x)]
    print("\nperf, 3600 s run without logs (self time, functions above 1.5 %):")
    print("\n".join(lines[:25]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", type=Path, default=REPO / "build", help="build tree with bin/tank-sil")
    ap.add_argument("--repeat", type=int, default=3, help="runs per case; the best wall time is reported")
    ap.add_argument("--perf", action="store_true", help="profile the 3600 s run with perf record (if installed)")
    args = ap.parse_args()
    print(f"SIL speed, paper_step with the fuzzy PID, {os.cpu_count()} CPUs, one core used, best of {args.repeat}")
    print(f"{'plant time':>10} | {'outputs':<22} | {'periods':>8} | {'wall':>9} | {'x real time':>11} | per period")
    print(f"{'-' * 10}-+-{'-' * 22}-+-{'-' * 8}-+-{'-' * 9}-+-{'-' * 11}-+-----------")
    hour_wall = None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for duration in (60.0, 3600.0):
            for logs in (False, True):
                cmd = sil_command(args.build_dir, duration, out, logs)
                best = min((one_run(cmd) for _ in range(args.repeat)), key=lambda x: x[2])
                periods, plant_s, wall_s = best
                what = "run.lcmlog + bus.log" if logs else "none (loop only)"
                print(
                    f"{duration:>8.0f} s | {what:<22} | {periods:>8} | {wall_s:>7.3f} s | {plant_s / wall_s:>11.0f} "
                    f"| {wall_s / periods * 1e6:.2f} us"
                )
                if duration == 3600.0 and not logs:
                    hour_wall = wall_s
        if args.perf:
            perf_report(sil_command(args.build_dir, 3600.0, out, False), out)
    assert hour_wall is not None
    verdict = "met" if hour_wall <= TARGET_S_PER_HOUR else "not met"
    print(f"\ntarget: 1 h of plant time in <= {TARGET_S_PER_HOUR:g} s wall: {hour_wall:.3f} s, {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
