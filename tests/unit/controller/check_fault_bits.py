"""Fault bits: controller_status_t's FAULT_* constants (protocol/lcm/controller_status_t.lcm) are the single source,
read by C through lcm-gen's header and by hiltools through lcm-gen's Python class. This check fails when
docs/controller.md's table (bit, name, trip or warning) differs from them, or when a CTRL_FAULT_* define left in
controller/supervisor.h gives a bit of its own that differs (one that refers to the generated constant passes)."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from hiltools import lcmtypes

ROW = re.compile(r"^\| (\d+) \| ([A-Z0-9_]+) \| (trip|warning) \|", re.M)
DEFINE = re.compile(r"^#define\s+CTRL_FAULT_(\w+)\s+(.*?)\s*(?:/\*.*)?$", re.M)
SHIFT = re.compile(r"^\(1u\s*<<\s*(\d+)\)$")


def main(header: Path, doc: Path) -> int:
    names = lcmtypes.fault_names()  # bit value -> name
    if not names:
        print("no controller_status_t FAULT_* constants: the LCM types could not be loaded (build first)")
        return 1
    trip = lcmtypes.trip_mask()
    by_name = {n: bit for bit, n in names.items()}
    problems = []
    rows = {int(m.group(1)): (m.group(2), m.group(3)) for m in ROW.finditer(doc.read_text())}
    for bit, name in sorted(names.items()):
        k = bit.bit_length() - 1
        if k not in rows or rows[k][0] != name:
            problems.append(f"bit {k} {name}: the docs table says {rows.get(k)}")
        elif (rows[k][1] == "trip") != bool(bit & trip):
            problems.append(
                f"bit {k} {name}: FAULT_TRIP_MASK says {'trip' if bit & trip else 'warning'}, the docs say {rows[k][1]}"
            )
    for k in sorted(set(rows) - {b.bit_length() - 1 for b in names}):
        problems.append(f"the docs list bit {k} {rows[k][0]}, controller_status_t has no such constant")
    for m in DEFINE.finditer(header.read_text()):
        name, value = m.group(1), m.group(2)
        if name == "TRIP_MASK" or f"FAULT_{name}" in value:
            continue
        shift = SHIFT.match(value)
        if name not in by_name:
            problems.append(f"{header.name}: CTRL_FAULT_{name} has no controller_status_t constant")
        elif shift is None:
            problems.append(f"{header.name}: CTRL_FAULT_{name} = {value}: neither (1u << N) nor the generated constant")
        elif 1 << int(shift.group(1)) != by_name[name]:
            problems.append(f"{header.name}: CTRL_FAULT_{name} = {value}, controller_status_t says {by_name[name]:#x}")
    for p in problems:
        print(p)
    return 1 if problems else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("header", type=Path, help="controller/supervisor.h")
    parser.add_argument("doc", type=Path, help="docs/controller.md")
    args = parser.parse_args()
    sys.exit(main(args.header, args.doc))
