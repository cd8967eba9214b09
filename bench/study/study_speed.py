#!/usr/bin/env python3
"""Wall time of a 1,024-run study of 100 s SIL runs on the local pool (issue 12 part 3: <= 60 s on 2 cores).

The study: paper_step (the PID, nonlinear rig, ideal sensors) for 100 s, with a1, a2, a3, A1, A2, the pump gain
and Tc each uniform within +-20 % (Latin hypercube, seed 1). It runs with a fresh results folder in a temporary
directory, so nothing is resumed. Before it, the cost of one run's parts is measured in this process (best of
5): tank-sil alone (its own wall time, from its summary line, and the child's CPU time; this run also writes the
LCM log), reading and decoding its status and truth records (and, for comparison, the same run's LCM log, which
studies decoded before), the analysis and the row. The study's time is printed against the last recorded one
(docs/studies.md, measured on a loaded machine too). Usage:

    .venv/bin/python bench/study/study_speed.py [--runs 1024] [--jobs N] [--algorithm pid|fuzzy]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))

from hiltools import analysis, lcmtypes, study, study_exec, study_run  # noqa: E402

BEFORE_1024_S = 96.5  # the recorded 1,024-run figure before the records (docs/studies.md)

STUDY = """
name = "speed"
scenario = "paper_step"
seed = 1
[sampling]
method = "lhs"
runs = {runs}
[parameters]
"scenario.duration_s" = 100.0
"controller.control.algorithm" = "{algorithm}"
"plant.model.a1" = {{ dist = "uniform", rel = 0.2 }}
"plant.model.a2" = {{ dist = "uniform", rel = 0.2 }}
"plant.model.a3" = {{ dist = "uniform", rel = 0.2 }}
"plant.model.area1" = {{ dist = "uniform", rel = 0.2 }}
"plant.model.area2" = {{ dist = "uniform", rel = 0.2 }}
"plant.pump_gain" = {{ dist = "uniform", rel = 0.2 }}
"plant.model.tc" = {{ dist = "uniform", rel = 0.2 }}
"""


def parts(task: study_run.RunTask) -> dict[str, float]:
    """Seconds of each part of one run, best of 5."""
    best: dict[str, float] = {}
    for _ in range(5):
        with tempfile.TemporaryDirectory(dir="/dev/shm" if os.path.isdir("/dev/shm") else None) as tmp:
            # The records (what a study reads) and, for the before/after figure, the LCM log of the same run.
            cmd = study_run.sil_command(task, Path(tmp)) + ["--lcm-log", str(Path(tmp) / "run.lcmlog")]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, check=True)
            t1 = time.perf_counter()
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            t2 = time.perf_counter()
            status = (Path(tmp) / study_run.STATUS_RECORDS).read_bytes()
            truth = (Path(tmp) / study_run.TRUTH_RECORDS).read_bytes()
            tel = study_run.decode_records(status, truth)
            t3 = time.perf_counter()
            study_run.decode_log((Path(tmp) / "run.lcmlog").read_bytes())
            t3_log = time.perf_counter()
        m = re.search(r"wall_s=([0-9.]+)", proc.stderr.decode())
        metrics = analysis.analyse(tel, task.scenario)
        t4 = time.perf_counter()
        study_run.flatten(metrics, 1.0)
        study_run.trajectory(tel, task.trajectory_step_s)
        t5 = time.perf_counter()
        got = {
            "tank-sil process (wall)": t1 - t0,
            "tank-sil loop (its wall_s)": float(m.group(1)) if m else float("nan"),
            "tank-sil CPU (user+sys)": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "read + decode records": t3 - t2,
            "(before: read + decode LCM log)": t3_log - t3,
            "analysis (metrics.json)": t4 - t3,
            "row + trajectory": t5 - t4,
        }
        for k, v in got.items():
            best[k] = min(best.get(k, v), v)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=1024, help="runs of the study (default: 1024)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    ap.add_argument("--algorithm", default="pid", choices=("pid", "fuzzy"), help="controller (default: pid)")
    args = ap.parse_args()
    build = lcmtypes.default_build_dir()
    lcmtypes.load_types(build)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "speed.toml"
        path.write_text(STUDY.format(runs=args.runs, algorithm=args.algorithm))
        st = study.load(path)
        p = study.plan(st)
        task = study_exec.make_tasks(p, build, study_run.binary_hashes(build), False, Path(tmp))[0]
        costs = parts(task)
        print(f"one run of 100 s ({args.algorithm}), best of 5:")
        for k, v in costs.items():
            print(f"  {k:28s} {v * 1e3:8.1f} ms")
        python = costs["read + decode records"] + costs["analysis (metrics.json)"] + costs["row + trajectory"]
        print(f"  {'Python per run':28s} {python * 1e3:8.1f} ms")
        jobs = args.jobs or os.cpu_count() or 1
        t0 = time.perf_counter()
        study_exec.sweep(path, out=Path(tmp) / "out", jobs=jobs, progress=False, plots=False)
        wall = time.perf_counter() - t0
    load = os.getloadavg()
    print(f"before (docs/studies.md, 16 Dec 2026): 1024 runs in {BEFORE_1024_S:.1f} s wall")
    print(
        f"study: {args.runs} runs of 100 s on a local pool of {jobs} processes: {wall:.1f} s wall, "
        f"{args.runs / wall:.1f} runs/s (target: 1024 runs in <= 60 s, {1024 / 60:.1f} runs/s); "
        f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
