#!/usr/bin/env python3
"""The tables of docs/studies.md, from the two shipped studies' results (hil sweep studies/*.toml).

    .venv/bin/python bench/study/doc_tables.py [--mc results/study-shootout_mc] [--op results/study-op_sweep]

Prints Markdown: per controller the Monte Carlo percentiles and failure counts, the nominal baseline (the
operating-point sweep's run at H2 = 9 cm, the same scenario on the nominal rig), where each controller loses,
and the operating-point sweep's figures per controller. Copies the plots to docs/img/study_*.png with --img.
"""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parents[2]
ORDER = ("paper_pid", "simc_1", "simc_2", "scheduled", "simc_2_ff", "fuzzy_paper", "fuzzy_improved")
METRICS = (
    ("step1_overshoot_pct", "overshoot, %", 2),
    ("step1_settling_time_s", "settling 2 %, s", 1),
    ("dist1_recovery_time_s", "drain recovery, s", 1),
    ("dist1_peak_deviation_cm", "drain peak, cm", 2),
    ("dist2_recovery_time_s", "close recovery, s", 1),
    ("max_true_h1_cm", "max H1, cm", 2),
)


def rows(folder: Path) -> list[dict[str, Any]]:
    return list(pq.read_table(folder / "table.parquet").to_pylist())


def vals(rs: list[dict[str, Any]], col: str) -> np.ndarray:
    return np.array([float(r[col]) for r in rs if isinstance(r.get(col), (int, float))], dtype=float)


def f(x: float, d: int) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{d}f}"


def mc_tables(mc: list[dict[str, Any]], nominal: dict[str, dict[str, Any]]) -> list[str]:
    L = ["| controller | " + " | ".join(f"{label} (nominal / p50 / p95 / worst)" for _, label, _ in METRICS) + " |"]
    L.append("|---" * (len(METRICS) + 1) + "|")
    worst_p95: dict[str, tuple[str, float]] = {}
    for v in ORDER:
        rs = [r for r in mc if r["variant"] == v]
        if not rs:
            continue
        cells = []
        kept = [r for r in rs if not r.get("tripped")]
        for col, _, d in METRICS:
            # The step is over before any trip (the first is after the drain opens); the drain's figures and max
            # H1 are of the runs that did not trip (a tripped run's pump is off: its tank 2 just drains).
            x = vals(rs if col.startswith("step") else kept, col)
            nom = nominal.get(v, {}).get(col)
            nom_s = f(float(nom), d) if isinstance(nom, (int, float)) else "-"
            if x.size == 0:
                cells.append(f"{nom_s} / - / - / -")
                continue
            worst = float(np.min(x)) if "deviation" in col else float(np.max(x))
            p95 = float(np.percentile(x, 5 if "deviation" in col else 95))
            cells.append(f"{nom_s} / {f(float(np.median(x)), d)} / {f(p95, d)} / {f(worst, d)}")
            score = -p95 if "deviation" in col else p95
            if col not in worst_p95 or score > worst_p95[col][1]:
                worst_p95[col] = (v, score)
        L.append(f"| {v} | " + " | ".join(cells) + " |")
    L += [
        "",
        "| controller | runs | SAFE trips (cause) | not settled | drain not recovered | close not recovered "
        "| spilled | faults seen in operation (runs) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in ORDER:
        rs = [r for r in mc if r["variant"] == v]
        if not rs:
            continue
        trips: dict[str, int] = {}
        for r in rs:
            if r.get("tripped"):
                trips[r["safe_cause_names"]] = trips.get(r["safe_cause_names"], 0) + 1
        faults: dict[str, int] = {}
        for r in rs:
            names = str(r.get("faults_in_operation") or "")
            inner = names[names.find("(") + 1 : names.rfind(")")] if "(" in names else ""
            for n in filter(None, (x.strip() for x in inner.split(","))):
                faults[n] = faults.get(n, 0) + 1
        ns = sum(1 for r in rs if r.get("step1_settled") is False)
        nr1 = sum(1 for r in rs if r.get("dist1_recovered") is False)
        nr2 = sum(1 for r in rs if r.get("dist2_recovered") is False)
        sp = sum(1 for r in rs if r.get("spilled"))
        err = sum(1 for r in rs if r.get("error"))
        trip_s = ", ".join(f"{n} x {c}" for c, n in sorted(trips.items(), key=lambda x: -x[1])) or "0"
        fault_s = ", ".join(f"{k} {n}" for k, n in sorted(faults.items(), key=lambda x: -x[1])) or "none"
        L.append(
            f"| {v} | {len(rs)}{f' ({err} failed)' if err else ''} | {trip_s} | {ns} | {nr1} | {nr2} | {sp} "
            f"| {fault_s} |"
        )
    L += ["", "Worst at the 95th percentile (5th for the drain's peak, a negative deviation): "]
    L.append(", ".join(f"{label}: **{worst_p95[col][0]}**" for col, label, _ in METRICS if col in worst_p95) + ".")
    return L


def op_tables(op: list[dict[str, Any]]) -> list[str]:
    key = "scenario.operating_point_cm"
    L = [
        "| controller | overshoot, % (OP 2 / 10 / 16 cm) | settling, s (2 / 10 / 16) | drain recovery, s (2 / 10) "
        "| SAFE trips at OP (cm) | setpoint refused at OP (cm) | drain not recovered at OP (cm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in ORDER:
        rs = sorted((r for r in op if r["variant"] == v), key=lambda r: r[key])
        if not rs:
            continue
        at = {round(r[key] + 1.0, 3): r for r in rs}

        def g(h: float, col: str, d: int, at: dict[float, dict[str, Any]] = at) -> str:
            x = at.get(h, {}).get(col)
            return f(float(x), d) if isinstance(x, (int, float)) else "-"

        trips = [f"{r[key] + 1:g}" for r in rs if r.get("tripped")]
        refused = [f"{r[key] + 1:g}" for r in rs if "SETPOINT_REJECTED" in str(r.get("faults_in_operation"))]
        nrec = [f"{r[key] + 1:g}" for r in rs if r.get("dist1_recovered") is False]

        def span(xs: list[str]) -> str:
            return "none" if not xs else (xs[0] if len(xs) == 1 else f"{xs[0]} .. {xs[-1]} ({len(xs)})")

        L.append(
            f"| {v} | {g(2, 'step1_overshoot_pct', 1)} / {g(10, 'step1_overshoot_pct', 1)} / "
            f"{g(16, 'step1_overshoot_pct', 1)} | {g(2, 'step1_settling_time_s', 1)} / "
            f"{g(10, 'step1_settling_time_s', 1)} / {g(16, 'step1_settling_time_s', 1)} | "
            f"{g(2, 'dist1_recovery_time_s', 1)} / {g(10, 'dist1_recovery_time_s', 1)} | {span(trips)} | "
            f"{span(refused)} | {span(nrec)} |"
        )
    return L


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mc", type=Path, default=REPO / "results" / "study-shootout_mc", help="Monte Carlo results")
    ap.add_argument("--op", type=Path, default=REPO / "results" / "study-op_sweep", help="operating-point results")
    ap.add_argument("--img", type=Path, default=None, help="copy the plots into this folder (docs/img)")
    args = ap.parse_args()
    op = rows(args.op)
    nominal = {r["variant"]: r for r in op if abs(r["scenario.operating_point_cm"] - 9.0) < 1e-9}
    out = ["## Monte Carlo", ""] + mc_tables(rows(args.mc), nominal) + ["", "## Operating points", ""] + op_tables(op)
    print("\n".join(out))
    if args.img is not None:
        for folder in (args.mc, args.op):
            for png in sorted(folder.glob("study_*.png")):
                shutil.copy(png, args.img / png.name)
                print(f"copied {png.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
