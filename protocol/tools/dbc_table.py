#!/usr/bin/env python3
"""Print the frame table of protocol/tank_rig.dbc as Markdown, or rewrite it into a document.

The README and docs/protocol.md carry the table between the lines ``<!-- frame-table:begin -->`` and
``<!-- frame-table:end -->``; ``--update FILE`` replaces only that region, so the table never drifts from the
DBC (tests/python/protocol/test_dbc_table.py fails when it does).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cantools
from cantools.database.can import Database, Message, Signal

REPO = Path(__file__).resolve().parents[2]
DEFAULT_DBC = REPO / "protocol" / "tank_rig.dbc"
BEGIN = "<!-- frame-table:begin -->"
END = "<!-- frame-table:end -->"


def load(dbc: Path) -> Database:
    db = cantools.database.load_file(str(dbc), strict=True)
    assert isinstance(db, Database)
    return db


def e2e_profile(message: Message) -> str:
    """The message's E2EProfile attribute as its enum label ("None" when absent)."""
    attrs = message.dbc.attributes if message.dbc is not None else {}
    attr = attrs.get("E2EProfile")
    if attr is None:
        return "None"
    choices = attr.definition.choices or []
    value = attr.value
    if isinstance(value, int) and 0 <= value < len(choices):
        return str(choices[value])
    return str(value)


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


# Longer value tables (EMCY error codes) are listed in docs/protocol.md, not in the overview table.
MAX_INLINE_CHOICES = 6


def describe_signal(signal: Signal) -> str:
    unit = f" {signal.unit}" if signal.unit else ""
    if signal.choices and len(signal.choices) <= MAX_INLINE_CHOICES:
        labels = ", ".join(f"{int(k)} {v}" for k, v in sorted(signal.choices.items(), key=lambda kv: int(kv[0])))
        return f"`{signal.name}` ({labels})"
    parts = f"`{signal.name}`"
    if signal.minimum is not None and signal.maximum is not None:
        parts += f" {_number(signal.minimum)}..{_number(signal.maximum)}{unit}"
    elif unit:
        parts += unit
    if signal.scale != 1:
        parts += f" (res. {_number(signal.scale)})"
    if signal.choices:
        parts += f", value table of {len(signal.choices)}"
    return parts


def table(db: Database) -> str:
    header = "| ID | Frame | Sender | Receivers | DLC | Cycle | E2E | Signals |"
    rule = "|---|---|---|---|---|---|---|---|"
    rows = [header, rule]
    for m in sorted(db.messages, key=lambda msg: msg.frame_id):
        cycle = f"{m.cycle_time} ms" if m.cycle_time else "event"
        profile = e2e_profile(m)
        e2e = "P11" if profile == "P11" else "no"
        signals = "; ".join(describe_signal(s) for s in m.signals)
        rows.append(
            f"| 0x{m.frame_id:03X} | {m.name} | {', '.join(m.senders)} | {', '.join(sorted(m.receivers))} "
            f"| {m.length} | {cycle} | {e2e} | {signals} |"
        )
    return "\n".join(rows) + "\n"


def replace_region(text: str, new_table: str, name: str) -> str:
    """Returns text with the region between the markers replaced; raises ValueError without the markers."""
    lines = text.splitlines(keepends=True)
    try:
        begin = next(i for i, line in enumerate(lines) if line.strip() == BEGIN)
        end = next(i for i, line in enumerate(lines) if line.strip() == END and i > begin)
    except StopIteration:
        raise ValueError(f"{name}: no '{BEGIN}' ... '{END}' region") from None
    return "".join(lines[: begin + 1]) + new_table + "".join(lines[end:])


def region(text: str) -> str | None:
    """The current content between the markers, or None if the markers are missing."""
    lines = text.splitlines(keepends=True)
    try:
        begin = next(i for i, line in enumerate(lines) if line.strip() == BEGIN)
        end = next(i for i, line in enumerate(lines) if line.strip() == END and i > begin)
    except StopIteration:
        return None
    return "".join(lines[begin + 1 : end])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dbc", type=Path, default=DEFAULT_DBC, help="DBC file (default: protocol/tank_rig.dbc)")
    parser.add_argument(
        "--update",
        type=Path,
        action="append",
        metavar="FILE",
        help="rewrite the frame-table region of FILE instead of printing (repeatable)",
    )
    args = parser.parse_args(argv)
    md = table(load(args.dbc))
    if not args.update:
        sys.stdout.write(md)
        return 0
    for path in args.update:
        try:
            old = path.read_text(encoding="utf-8")
            new = replace_region(old, md, str(path))
        except (OSError, ValueError) as exc:
            print(f"dbc_table: {exc}", file=sys.stderr)
            return 1
        if new != old:
            path.write_text(new, encoding="utf-8")
            print(f"dbc_table: updated {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
