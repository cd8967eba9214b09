#!/usr/bin/env python3
"""Loop timing of tank-controller in realtime mode, measured on the bus: period jitter and LEVEL2 -> PUMP_CMD
latency, as histograms and percentiles.

    loop_timing.py BUS_LOG [BUS_LOG ...]       analyse bus logs (candump -L / -l format, as `hil run` writes)
    loop_timing.py --run [--controller fuzzy] [--duration 30] [--repeat N] [--out DIR] [--label NAME]
                                               run `scripts/hil run paper_step --time realtime` here first
                                               (needs vcan0: inside scripts/vcan-sandbox, or natively);
                                               --repeat N runs it N times and counts the runs without a SAFE
                                               trip (the robustness figure of docs/sandbox.md)

Why the bus log and not the controller's telemetry: the kernel stamps every frame when it is sent on the
interface (candump reads SO_TIMESTAMP, CLOCK_REALTIME), which is what the pump drive and the sensors see, with
no help from the process under test and no LCM recorder that may fall behind; the same measurement works on the
real rig (candump -L can0). The telemetry's own period_jitter_us (the lateness of each period's start) is
printed beside it when a telemetry.csv lies next to the log.

- Period jitter: every period ends with SYNC. Its lateness behind the period's deadline on the ideal grid
  (phase + k * P, the phase estimated from the SYNCs themselves; after an overrun the deadline is the grid point
  after the one reached, as the controller skips missed periods) is the tick's lateness plus the time from the
  wake-up to the SYNC (reading frames, the compute step, PUMP_CMD and CTRL_STATUS).
- LEVEL2 -> PUMP_CMD latency: for each LEVEL2 frame, the time to the first PUMP_CMD after it, which is the
  command computed from it (the controller reads all frames that arrived before its period starts, then sends
  PUMP_CMD first). In realtime the sensors send at their own rate, not in step with the controller, so even a
  perfect loop shows a latency spread over [compute time, P + compute time]; what lies beyond P is lateness. A
  LEVEL2 that arrives during a period's compute time (a few us natively, ~0.3 ms under QEMU TCG) is counted
  against that period's PUMP_CMD, too early by one period: at most compute/P of the frames.

Emulated figures (UML, QEMU TCG) are no bound for native ones, in either direction: the emulators add their own
delays, and a native machine has its own (other load, power management, interrupts). Measure natively.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SYNC_ID = 0x080
PUMP_CMD_ID = 0x100
LEVEL2_ID = 0x111
PERIOD_S = 0.01
PERCENTILES = (50.0, 90.0, 99.0, 99.9)
# How far below the median SYNC the on-time ones may lie (the median's own lateness must be smaller), s.
PHASE_WINDOW_S = 0.001
# Histogram bin edges, us: fine below a period, coarse above.
BINS_US = (0, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 12000, 15000, 20000, 50000, 100000)


@dataclass(frozen=True)
class Frame:
    t_s: float  # kernel timestamp, s since the epoch
    can_id: int
    data: bytes


def read_bus_log(path: Path) -> list[Frame]:
    """Frames of a candump -L / -l log: '(1797440175.254799) vcan0 111#A480282300000000'."""
    frames: list[Frame] = []
    with path.open() as f:
        for n, line in enumerate(f, start=1):
            parts = line.split()
            if len(parts) < 3 or not parts[0].startswith("("):
                continue
            try:
                ident, _, payload = parts[2].partition("#")
                frames.append(Frame(float(parts[0].strip("()")), int(ident, 16), bytes.fromhex(payload)))
            except ValueError as exc:
                raise ValueError(f"{path}:{n}: not a candump -L line ({exc}): {line.strip()!r}") from None
    return frames


def sync_lateness_us(frames: list[Frame], period_s: float = PERIOD_S) -> np.ndarray:
    """Lateness of each SYNC behind the deadline of its period, us (>= 0).

    The controller's periods start on a grid phase + k * P. A late tick runs the period at once; one later than a
    whole period skips the missed ones and continues from the grid point it reached (its SYNC counter counts
    periods run, not grid points). So the deadline of each period is the grid point after the one its
    predecessor reached. The phase is estimated from the bulk of the SYNCs, which come about on time: the
    1st percentile of the residues (time mod P) from PHASE_WINDOW_S below the median residue up to it (not the
    minimum: a late SYNC whose residue wraps around below the bulk must not be taken for an early one)."""
    t = np.array([fr.t_s for fr in frames if fr.can_id == SYNC_ID])
    if t.size < 2:
        return np.array([])
    rel = t - t[0]
    residue = np.mod(rel + period_s / 2, period_s) - period_s / 2  # in [-P/2, P/2)
    median = np.median(residue)
    bulk = residue[(residue >= median - PHASE_WINDOW_S) & (residue <= median)]
    phase = float(np.percentile(bulk, 1.0))
    reached = np.floor((rel - phase) / period_s + 1e-9)
    deadline = np.empty_like(rel)
    deadline[0] = phase + reached[0] * period_s
    deadline[1:] = phase + (reached[:-1] + 1) * period_s
    return np.maximum(rel - deadline, 0.0) * 1e6


def level2_latency_us(frames: list[Frame]) -> np.ndarray:
    """For each LEVEL2 frame sent while the controller runs (after its first PUMP_CMD: the plant starts first),
    the time to the first PUMP_CMD after it, us."""
    out: list[float] = []
    pending: list[float] = []
    running = False
    for fr in frames:
        if fr.can_id == LEVEL2_ID and running:
            pending.append(fr.t_s)
        elif fr.can_id == PUMP_CMD_ID:
            running = True
            out.extend((fr.t_s - t) * 1e6 for t in pending)
            pending = []
    return np.array(out)


def missing_syncs(frames: list[Frame]) -> int:
    """SYNC frames the log lacks: the counter counts the periods run, so any step but 1 is a frame candump lost
    (its socket buffer overflowed), which would also distort the latency."""
    counters = [fr.data[0] for fr in frames if fr.can_id == SYNC_ID and fr.data]
    return sum((b - a) % 256 - 1 for a, b in itertools.pairwise(counters) if (b - a) % 256 != 1)


def percentiles(x: np.ndarray) -> dict[str, float]:
    if x.size == 0:
        return {}
    result = {f"p{p:g}": float(np.percentile(x, p)) for p in PERCENTILES}
    result["max"] = float(x.max())
    result["n"] = float(x.size)
    return result


def format_summary(name: str, x: np.ndarray) -> str:
    if x.size == 0:
        return f"{name}: no samples"
    p = percentiles(x)
    cells = "  ".join(f"{k} {v / 1000:.3f} ms" for k, v in p.items() if k != "n")
    return f"{name} ({x.size} samples): {cells}"


def format_histogram(x: np.ndarray, width: int = 50) -> str:
    if x.size == 0:
        return ""
    edges = list(BINS_US) + [max(float(x.max()), BINS_US[-1]) + 1]
    counts, _ = np.histogram(x, bins=edges)
    peak = max(int(counts.max()), 1)
    lines = []
    for lo, hi, c in zip(edges[:-1], edges[1:], counts, strict=True):
        label = f"{lo / 1000:7.2f} - {hi / 1000:7.2f} ms" if hi != edges[-1] else f"{lo / 1000:7.2f} ms -          "
        bar = "#" * (round(width * int(c) / peak) if c else 0)
        lines.append(f"  {label} {int(c):7d} {100 * c / x.size:6.2f} % {bar}")
    return "\n".join(lines)


def telemetry_jitter_us(run_dir: Path) -> np.ndarray:
    path = run_dir / "telemetry.csv"
    if not path.exists():
        return np.array([])
    import csv

    with path.open(newline="") as f:
        return np.array([float(r["period_jitter_us"]) for r in csv.DictReader(f)])


def analyse(bus_log: Path, label: str) -> dict[str, object]:
    frames = read_bus_log(bus_log)
    jitter = sync_lateness_us(frames)
    latency = level2_latency_us(frames)
    own = telemetry_jitter_us(bus_log.parent)
    print(f"== {label}: {bus_log}")
    lost = missing_syncs(frames)
    if lost:
        print(
            f"warning: {lost} SYNC frames are missing from the log (candump fell behind): the figures are not reliable"
        )
    print(format_summary("period jitter (SYNC lateness on the bus)", jitter))
    print(format_histogram(jitter))
    print(format_summary("LEVEL2 -> PUMP_CMD latency", latency))
    print(format_histogram(latency))
    if own.size:
        print(format_summary("period jitter (controller telemetry, period_jitter_us)", own))
    return {
        "label": label,
        "bus_log": str(bus_log),
        "missing_syncs": lost,
        "period_jitter_us": percentiles(jitter),
        "level2_to_pump_cmd_us": percentiles(latency),
        "telemetry_period_jitter_us": percentiles(own),
    }


def first_safe_t(run_dir: Path) -> float | None:
    """Controller time of the run's first SAFE (None: no trip), from its metrics.json."""
    path = run_dir / "metrics.json"
    if not path.exists():
        raise SystemExit(f"loop_timing: {path} is missing: the run did not produce results")
    return json.loads(path.read_text())["states"]["first_safe_t"]


def run_here(controller: str, duration_s: float, out: Path) -> Path:
    if not Path("/sys/class/net/vcan0").exists():
        raise SystemExit("loop_timing: no vcan0 here: run inside scripts/vcan-sandbox [--kernel qemu] (or natively)")
    cmd = [
        str(REPO / "scripts" / "hil"),
        "run",
        "paper_step",
        "--controller",
        controller,
        "--time",
        "realtime",
        "--duration",
        repr(duration_s),
        "--out",
        str(out),
        "--no-progress",
        "--no-plots",
        "--no-sandbox",
    ]
    print("loop_timing: " + " ".join(cmd), file=sys.stderr)
    rc = subprocess.run(cmd, stdin=subprocess.DEVNULL, check=False).returncode
    if rc != 0:
        print(f"loop_timing: hil run exited {rc} (a SAFE trip is reported, the timing still counts)", file=sys.stderr)
    return out / "bus.log"


def environment() -> str:
    kernel = os.uname().release
    where = "native"
    if os.environ.get("TANK_IN_SANDBOX") == "1":
        where = "QEMU guest" if kernel.endswith("amd64") else "UML guest"
    return f"{where}, kernel {kernel}, {os.cpu_count()} CPU(s)"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("logs", nargs="*", type=Path, metavar="BUS_LOG", help="candump -L logs to analyse")
    ap.add_argument("--run", action="store_true", help="run a realtime paper_step here first and analyse it")
    ap.add_argument("--controller", choices=("pid", "fuzzy"), default="fuzzy")
    ap.add_argument("--duration", type=float, default=30.0, help="controller time of the run, s (default 30)")
    ap.add_argument("--repeat", type=int, default=1, help="with --run: how many runs, one after another")
    ap.add_argument("--out", type=Path, default=None, help="folder of the run (default: a temporary one)")
    ap.add_argument(
        "--label",
        default=None,
        help="name of the figures in the output (default: the environment of --run, else 'recorded')",
    )
    ap.add_argument("--json", type=Path, default=None, help="also write the percentiles to this JSON file")
    args = ap.parse_args()
    if not args.run and not args.logs:
        ap.error("give BUS_LOG files, or --run")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for log in args.logs:
            results.append(analyse(log, args.label or "recorded"))
        safe_trips = []
        for k in range(args.repeat if args.run else 0):
            run_dir = (args.out or Path(tmp)) / (f"run-{k:02d}" if args.repeat > 1 or args.out is None else "")
            log = run_here(args.controller, args.duration, run_dir)
            results.append(analyse(log, args.label or environment()))
            results[-1]["first_safe_t"] = first_safe_t(run_dir)
            safe_trips.append(results[-1]["first_safe_t"])
            print(
                f"run {k + 1}/{args.repeat}: "
                + ("no SAFE trip" if safe_trips[-1] is None else f"SAFE at controller time {safe_trips[-1]} s")
            )
        if len(safe_trips) > 1:
            ok = sum(t is None for t in safe_trips)
            print(
                f"== {ok} of {len(safe_trips)} realtime paper_step runs ({args.controller}, {args.duration:g} s) "
                "without a SAFE trip"
            )
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
