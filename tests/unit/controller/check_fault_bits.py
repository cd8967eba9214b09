"""CTRL_FAULT_* bits: controller/supervisor.h is the single source. scripts/hiltools reads the names from the
header with the regular expression below, and docs/controller.md lists them in a table; this check fails
when a define stops matching (e.g. a formatter wrapped it) or a name, bit or kind in the docs differs."""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

# The same expression as scripts/hiltools/lcmtypes.py fault_names().
DEFINE = re.compile(r"#define\s+CTRL_FAULT_(\w+)\s+\(1u\s*<<\s*(\d+)\)")
ROW = re.compile(r"^\| (\d+) \| ([A-Z0-9_]+) \| (trip|warning) \|", re.M)


def main(header: Path, doc: Path) -> int:
    text = header.read_text()
    defines = {int(m.group(2)): m.group(1) for m in DEFINE.finditer(text)}
    declared = set(re.findall(r"#define\s+CTRL_FAULT_(\w+)", text)) - {"TRIP_MASK"}
    problems = []
    if set(defines.values()) != declared:
        problems.append(f"defines not on one line (the scripts cannot read them): {sorted(declared - set(defines.values()))}")
    rows = {int(m.group(1)): (m.group(2), m.group(3)) for m in ROW.finditer(doc.read_text())}
    for bit, name in sorted(defines.items()):
        if bit not in rows or rows[bit][0] != name:
            problems.append(f"bit {bit} {name}: docs table says {rows.get(bit)}")
        elif (rows[bit][1] == "trip") != (bit < 15):
            problems.append(f"bit {bit} {name}: trip bits are 0..14 (CTRL_FAULT_TRIP_MASK), docs say {rows[bit][1]}")
    for bit in sorted(set(rows) - set(defines)):
        problems.append(f"docs list bit {bit} {rows[bit][0]}, supervisor.h has no such define")
    for p in problems:
        print(p)
    return 1 if problems else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("header", type=Path, help="controller/supervisor.h")
    parser.add_argument("doc", type=Path, help="docs/controller.md")
    args = parser.parse_args()
    sys.exit(main(args.header, args.doc))
