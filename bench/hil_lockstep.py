#!/usr/bin/env python3
"""Issue 12 part 3 (speed), HIL lockstep: wall seconds per 100 s of plant time over the CAN bus in the sandbox.

Runs `hil run paper_step --controller C --duration 100` (10,000 lockstep periods of 10 ms) for the PID and the
fuzzy PID, "before" and "after" side by side in one sandbox, alternating, --repeat times each, and prints the
median of each:

  run      the run itself (metrics.json run.wall_time_s: plant, controller and recorder from the first start to
           the last stop; what the lockstep costs),
  command  the whole `hil run` (Python start-up, the run, the analysis and the plots),
  periods  controller periods per wall second of the run.

"after" is this build (build/, tank-record as the recorder). "before" is --base-build-dir (a build tree of the
checkout before the change, e.g. main; default: this build) with TANK_HIL_RECORDER=python, the recorder of
before tank-record (a Python LCM handler writing run.lcmlog, candump writing bus.log). With a base build the
ratio covers every change (the C binaries' system calls too), without one only the recorder's share.

The telemetry of every run is compared with the first run of its controller (compute_time_us masked, the column
the golden check masks too): a speed-up must not change a run. A run with LOCKSTEP_TIMEOUT periods (the
controller's 0.2 s wall-clock wait for PUMP_FB ran out: the machine's load) is timed but named and not compared.
Wall times depend on the load of the host (the guest cannot see it: note it with the figures); the ratio of the
medians taken side by side is the figure to quote.

    scripts/vcan-sandbox -- .venv/bin/python bench/hil_lockstep.py [--base-build-dir DIR] [--repeat 3]

Started outside the sandbox (no vcan0) it runs itself inside scripts/vcan-sandbox. Prints figures only; it is
not a test.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONTROLLERS = ("pid", "fuzzy")
# Wall-clock columns of telemetry.csv, left out of the identity check (as tests/golden/golden.py does).
MASKED = ("compute_time_us",)
# controller_status_t.FAULT_LOCKSTEP_TIMEOUT: a period that advanced without PUMP_FB after time.lockstep_timeout of
# wall clock; on a loaded machine that happens and changes the run (docs/controller.md).
LOCKSTEP_TIMEOUT_BIT = 0x200000


def telemetry_rows(out: Path) -> list[list[str]]:
    with (out / "telemetry.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    masked = {i for i, name in enumerate(rows[0]) if name in MASKED}
    return [[c for i, c in enumerate(r) if i not in masked] for r in rows]


def lockstep_timeouts(rows: list[list[str]]) -> int:
    """Periods whose fault_bits carry LOCKSTEP_TIMEOUT."""
    col = rows[0].index("fault_bits")
    return sum(1 for r in rows[1:] if int(r[col]) & LOCKSTEP_TIMEOUT_BIT)


def difference(ref: list[list[str]], rows: list[list[str]]) -> str:
    """Where a run's telemetry leaves the reference's: rows, first row and columns that differ."""
    if len(ref) != len(rows):
        return f"telemetry differs: {len(rows) - 1} rows instead of {len(ref) - 1}"
    bad = [i for i, (a, b) in enumerate(zip(ref, rows, strict=True)) if a != b]
    cols = [ref[0][j] for j, (a, b) in enumerate(zip(ref[bad[0]], rows[bad[0]], strict=True)) if a != b]
    return f"telemetry differs in {len(bad)} rows, the first at t = {rows[bad[0]][0]} s, columns {', '.join(cols)}"


def one_run(controller: str, build: Path, python_recorder: bool, duration: float, out: Path) -> tuple[float, float]:
    """One `hil run`; returns (run wall s from metrics.json, whole command wall s)."""
    env = dict(os.environ)
    if python_recorder:
        env["TANK_HIL_RECORDER"] = "python"
    else:
        env.pop("TANK_HIL_RECORDER", None)
    cmd = [str(REPO / "scripts" / "hil"), "run", "paper_step", "--controller", controller]
    cmd += ["--duration", repr(duration), "--build-dir", str(build), "--out", str(out), "--no-progress"]
    t0 = time.monotonic()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    whole = time.monotonic() - t0
    if r.returncode != 0:
        sys.exit(f"hil_lockstep: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    metrics = json.loads((out / "metrics.json").read_text())
    return float(metrics["run"]["wall_time_s"]), whole


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build-dir", type=Path, default=REPO / "build", help="this build (default: build/)")
    ap.add_argument(
        "--base-build-dir",
        type=Path,
        default=None,
        help="build tree of the 'before' binaries (bin/tank-plant, bin/tank-controller, lcmtypes/); default: "
        "--build-dir, so that only the recorder differs",
    )
    ap.add_argument("--repeat", type=int, default=3, help="runs of each variant and controller (default 3)")
    ap.add_argument("--duration", type=float, default=100.0, help="plant time per run, s (default 100)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma-separated (default pid,fuzzy)")
    ap.add_argument("--out", type=Path, default=None, help="keep every run's result folder here (default: none kept)")
    args = ap.parse_args()
    if args.repeat < 1 or args.duration <= 0:
        ap.error("--repeat must be >= 1 and --duration > 0")
    controllers = [c for c in args.controllers.split(",") if c]
    if any(c not in CONTROLLERS for c in controllers):
        ap.error(f"--controllers: allowed {', '.join(CONTROLLERS)}")
    if not Path("/sys/class/net/vcan0").exists() and os.environ.get("TANK_IN_SANDBOX") != "1":
        cmd = [str(REPO / "scripts" / "vcan-sandbox"), "--timeout", "3600", "--", sys.executable, *sys.argv]
        return subprocess.run(cmd).returncode
    base = args.base_build_dir or args.build_dir
    variants = (("before", base, True), ("after", args.build_dir, False))
    periods = round(args.duration / 0.01)
    results: dict[tuple[str, str], list[tuple[float, float]]] = {}
    identical = True
    with tempfile.TemporaryDirectory(prefix="hil_lockstep.") as scratch:
        tmp = args.out or Path(scratch)
        for controller in controllers:
            reference: list[list[str]] | None = None
            for k in range(args.repeat):
                for name, build, python_recorder in variants if k % 2 == 0 else reversed(variants):
                    out = tmp / f"{controller}-{name}-{k}"
                    results.setdefault((controller, name), []).append(
                        one_run(controller, build, python_recorder, args.duration, out)
                    )
                    rows = telemetry_rows(out)
                    late = lockstep_timeouts(rows)
                    if late:
                        # The machine's load, not the code: such a run is timed but not compared.
                        print(
                            f"hil_lockstep: {controller} {name} run {k}: {late} periods with LOCKSTEP_TIMEOUT "
                            "(the 0.2 s wall-clock wait ran out under load): not compared",
                            file=sys.stderr,
                        )
                    elif reference is None:
                        reference = rows
                    elif rows != reference:
                        identical = False
                        print(
                            f"hil_lockstep: {controller} {name} run {k}: {difference(reference, rows)}", file=sys.stderr
                        )
    print(
        f"HIL lockstep in the sandbox: paper_step, {args.duration:g} s of plant time ({periods} periods), "
        f"median of {args.repeat}"
    )
    print(f"before: {base} with TANK_HIL_RECORDER=python; after: {args.build_dir} with tank-record")
    print(f"{'controller':<11}{'variant':<8}{'run s':>8}{'per 100 s':>11}{'periods/s':>11}{'command s':>11}")
    for controller in controllers:
        med: dict[str, tuple[float, float]] = {}
        for name, _, _ in variants:
            runs = results[(controller, name)]
            run_s = statistics.median(r for r, _ in runs)
            whole_s = statistics.median(w for _, w in runs)
            med[name] = (run_s, whole_s)
            print(
                f"{controller:<11}{name:<8}{run_s:>8.2f}{run_s * 100.0 / args.duration:>11.2f}"
                f"{periods / run_s:>11.0f}{whole_s:>11.2f}"
            )
        print(
            f"{controller:<11}{'ratio':<8}{med['before'][0] / med['after'][0]:>8.2f}x"
            f"{'':>22}{med['before'][1] / med['after'][1]:>10.2f}x"
        )
    print(f"telemetry identical across the compared runs (compute_time_us masked): {'yes' if identical else 'NO'}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
