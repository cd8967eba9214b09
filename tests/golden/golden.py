#!/usr/bin/env python3
"""Golden lockstep telemetry of the demo runs: record it once, check later runs against it byte for byte.

A lockstep run reads no clock, so every telemetry.csv column is a function of the code, the scenario and the
seed, except compute_time_us (CPU time of the control step, measured on the wall clock): that column is
masked before hashing. The manifest keeps, per run, the row count, the hash of the whole masked file, one
hash per column and one per block of BLOCK_ROWS rows, so a mismatch names the columns and the first block
(plant time) where the run departs from the golden without storing megabytes of CSV in the repository.

    golden.py record RESULTS_DIR [--manifest FILE]   # RESULTS_DIR as written by `hil compare` (or the demo)
    golden.py check RESULTS_DIR [--manifest FILE]    # exit 0 when every run matches, 1 with a report if not
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

MASKED_COLUMNS = ("compute_time_us",)
BLOCK_ROWS = 1000
DEFAULT_MANIFEST = Path(__file__).resolve().parent / "demo_telemetry.json"
SCENARIOS = ("paper_step_linear", "paper_step", "paper_disturbance_linear", "paper_disturbance")
CONTROLLERS = ("pid", "fuzzy")


def _digest(parts: list[str]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\n")
    return h.hexdigest()


def fingerprint(csv_path: Path) -> dict[str, object]:
    """Hashes of one telemetry.csv with the wall-clock columns masked (split on ',' exactly as written)."""
    lines = csv_path.read_text().splitlines()
    if not lines:
        raise ValueError(f"{csv_path}: empty file")
    header = lines[0].split(",")
    masked = [i for i, name in enumerate(header) if name in MASKED_COLUMNS]
    rows = [line.split(",") for line in lines[1:]]
    for n, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise ValueError(f"{csv_path}:{n}: {len(row)} fields, header has {len(header)}")
        for i in masked:
            row[i] = "*"
    joined = [",".join(r) for r in rows]
    columns = {name: _digest([r[i] for r in rows]) for i, name in enumerate(header) if i not in masked}
    blocks = [_digest(joined[k : k + BLOCK_ROWS]) for k in range(0, len(joined), BLOCK_ROWS)]
    return {
        "rows": len(rows),
        "header": _digest([lines[0]]),
        "file": _digest([lines[0], *joined]),
        "columns": columns,
        "blocks": blocks,
    }


def runs(results: Path) -> dict[str, Path]:
    found = {}
    for scenario in SCENARIOS:
        for controller in CONTROLLERS:
            found[f"{scenario}/{controller}"] = results / scenario / controller / "telemetry.csv"
    return found


def record(results: Path, manifest: Path) -> int:
    out: dict[str, object] = {"masked_columns": list(MASKED_COLUMNS), "block_rows": BLOCK_ROWS, "runs": {}}
    table: dict[str, object] = {}
    for name, path in runs(results).items():
        if not path.is_file():
            print(f"golden: {path} missing: run `scripts/hil compare {' '.join(SCENARIOS)}` first", file=sys.stderr)
            return 2
        table[name] = fingerprint(path)
    out["runs"] = table
    manifest.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"golden: recorded {len(table)} runs into {manifest}")
    return 0


def compare(name: str, want: dict[str, object], got: dict[str, object]) -> list[str]:
    if want["file"] == got["file"]:
        return []
    problems = []
    if want["rows"] != got["rows"]:
        problems.append(f"{name}: {got['rows']} rows, golden {want['rows']}")
    if want["header"] != got["header"]:
        problems.append(f"{name}: the header (column names or order) differs")
    want_cols = want["columns"]
    got_cols = got["columns"]
    assert isinstance(want_cols, dict) and isinstance(got_cols, dict)
    cols = [c for c in want_cols if got_cols.get(c) != want_cols[c]]
    if cols:
        problems.append(f"{name}: columns that differ: {', '.join(cols)}")
    want_blocks = want["blocks"]
    got_blocks = got["blocks"]
    assert isinstance(want_blocks, list) and isinstance(got_blocks, list)
    for k, (a, b) in enumerate(zip(want_blocks, got_blocks, strict=False)):
        if a != b:
            problems.append(
                f"{name}: first difference in rows {k * BLOCK_ROWS + 1}-{(k + 1) * BLOCK_ROWS} (row 1 = cycle 0)"
            )
            break
    return problems or [f"{name}: the file differs"]


def check(results: Path, manifest: Path) -> int:
    golden = json.loads(manifest.read_text())
    if golden.get("masked_columns") != list(MASKED_COLUMNS) or golden.get("block_rows") != BLOCK_ROWS:
        print(f"golden: {manifest} was recorded with other settings; record it again", file=sys.stderr)
        return 2
    problems: list[str] = []
    for name, path in runs(results).items():
        if not path.is_file():
            problems.append(f"{name}: {path} missing")
            continue
        problems += compare(name, golden["runs"][name], fingerprint(path))
    for p in problems:
        print(f"golden: {p}")
    n = len(golden["runs"])
    print(f"golden: {n - len({p.split(':')[0] for p in problems})} of {n} runs identical to the golden")
    return 1 if problems else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("action", choices=("record", "check"), help="record a manifest, or check runs against it")
    p.add_argument("results", type=Path, help="folder written by `hil compare` (SCENARIO/CONTROLLER/telemetry.csv)")
    p.add_argument("--manifest", type=Path, default=DEFAULT_MANIFEST, help="manifest file (default: %(default)s)")
    a = p.parse_args(argv)
    return record(a.results, a.manifest) if a.action == "record" else check(a.results, a.manifest)


if __name__ == "__main__":
    sys.exit(main())
