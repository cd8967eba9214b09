"""Telemetry tables from an LCM log: one row per controller period, joined with the plant's truth where present.

Columns and units: docs/experiments.md ("telemetry.csv"). A log from the real rig has no TANK_PLANT_TRUTH; the
truth columns are then NaN and everything else works the same.
"""

from __future__ import annotations

import csv
import functools
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import dbc, lcmtypes
from .lcmtypes import CH_BUS, CH_STATUS, CH_TRUTH

# How the LCM types' fields become telemetry.csv columns. Every controller_status_t field, in the type's order,
# except: controller time utime becomes t (s, the first column); the wall clock is left out (not reproducible).
STATUS_LEFT_OUT = ("utime", "wall_utime")
# The plant_truth_t fields recorded, in the csv's order: levels and flows, the disturbances and coefficients in
# force, spills, the watchdog and the injected faults; its sample counter, solver statistics, pacing and model
# codes are left out.
TRUTH_RECORDED = (
    "h1_cm",
    "h2_cm",
    "q_pump_cm3s",
    "q_cmd_cm3s",
    "q12_cm3s",
    "qd1_cm3s",
    "qd2_cm3s",
    "a1",
    "a2",
    "a3",
    "spilled1_cm3",
    "spilled2_cm3",
    "overflow1",
    "overflow2",
    "sensor1_fault",
    "sensor2_fault",
    "pump_watchdog_tripped",
)
# Truth of what the controller also reports (received or commanded) is told apart by the prefix true_.
TRUTH_PREFIXED = ("h1_cm", "h2_cm", "q_pump_cm3s", "q_cmd_cm3s")
# Units leave the column names (docs/experiments.md gives them); the timing columns keep theirs.
UNIT_SUFFIXES = ("_cm3s", "_cm3", "_cm")
# Derived: the state's name (DBC value table) after the controller's columns.
STATE_NAME = "state_name"
_INT_TYPES = ("int8_t", "int16_t", "int32_t", "int64_t", "boolean", "byte")


def _column_name(fld: str) -> str:
    for suffix in UNIT_SUFFIXES:
        if fld.endswith(suffix):
            return fld.removesuffix(suffix)
    return fld


@dataclass(frozen=True)
class Columns:
    """The telemetry.csv layout, derived from controller_status_t and plant_truth_t."""

    status: tuple[tuple[str, str], ...]  # (csv column, controller_status_t field)
    truth: tuple[tuple[str, str], ...]  # (csv column, plant_truth_t field)
    integers: frozenset[str]  # columns written as integers (integer and boolean fields)

    @property
    def csv(self) -> tuple[str, ...]:
        return ("t",) + tuple(c for c, _ in self.status) + (STATE_NAME,) + tuple(c for c, _ in self.truth)


def _fields(lcm_type: Any) -> list[tuple[str, str]]:
    return list(zip(lcm_type.__slots__, lcm_type.__typenames__, strict=True))


@functools.cache
def columns() -> Columns:
    """The layout, from the LCM types already loaded (read_log loads them from its build tree) or found now."""
    types = lcmtypes.load_types()
    status = [(f, t) for f, t in _fields(types.controller_status_t) if f not in STATUS_LEFT_OUT]
    truth_fields = dict(_fields(types.plant_truth_t))
    missing = [f for f in TRUTH_RECORDED if f not in truth_fields]
    if missing:
        raise RuntimeError(f"plant_truth_t has no field(s) {', '.join(missing)} (protocol/lcm/plant_truth_t.lcm)")
    truth = [(f, truth_fields[f]) for f in TRUTH_RECORDED]
    status_cols = tuple((_column_name(f), f) for f, _ in status)
    truth_cols = tuple((("true_" if f in TRUTH_PREFIXED else "") + _column_name(f), f) for f, _ in truth)
    integers = frozenset(
        c for (c, _), (_, t) in zip(status_cols + truth_cols, status + truth, strict=True) if t in _INT_TYPES
    )
    return Columns(status_cols, truth_cols, integers)


@dataclass
class Telemetry:
    """Columns as NumPy float arrays of equal length (NaN where unknown), plus what else the log held."""

    columns: dict[str, np.ndarray]
    has_truth: bool
    join: str  # how truth was matched to controller periods: "utime", "receive" or "none"
    counts: dict[str, int] = field(default_factory=dict)
    decode_errors: int = 0
    bus_stats: dict[str, Any] = field(default_factory=dict)  # last bus_stats_t per node
    truth_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    truth_max_h1: float = float("nan")
    truth_max_h2: float = float("nan")

    def __len__(self) -> int:
        return int(self.columns["t"].size)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


# numpy dtypes of LCM's fixed-size primitive fields (big-endian on the wire; a boolean is one byte, 0 or 1).
_LCM_DTYPES = {
    "int8_t": "i1",
    "int16_t": ">i2",
    "int32_t": ">i4",
    "int64_t": ">i8",
    "float": ">f4",
    "double": ">f8",
    "boolean": "?",
    "byte": "u1",
}


def _record_dtype(lcm_type: Any) -> np.dtype[Any]:
    """The wire layout of an LCM type of fixed-size primitive fields as a numpy structured dtype."""
    fields = _fields(lcm_type)
    dims = getattr(lcm_type, "__dimensions__", [None] * len(fields))
    if any(t not in _LCM_DTYPES for _, t in fields) or any(d is not None for d in dims):
        raise RuntimeError(f"{lcm_type.__name__} has fields that are not fixed-size primitives: not decodable in bulk")
    return np.dtype([(f, _LCM_DTYPES[t]) for f, t in fields])


def _decode_all(lcm_type: Any, events: list[tuple[int, bytes]]) -> tuple[np.ndarray, np.ndarray, int]:
    """(receive times, records, errors): the payloads decoded in one call instead of one Python decode per message
    (a 100 s run holds 20,000); a payload without the type's fingerprint and size is an error (another type version
    on that channel), as LCM's decode refuses it."""
    dtype = _record_dtype(lcm_type)
    fingerprint = lcm_type._get_packed_fingerprint()
    size = 8 + dtype.itemsize
    good = [len(d) == size and d[:8] == fingerprint for _, d in events]
    body = b"".join(d[8:] for (_, d), ok in zip(events, good, strict=True) if ok)
    recv = np.array([t for (t, _), ok in zip(events, good, strict=True) if ok], dtype=np.int64)
    return recv, np.frombuffer(body, dtype=dtype), good.count(False)


def _records(messages: list[tuple[int, Any]]) -> tuple[np.ndarray, np.ndarray] | None:
    """Decoded messages as (receive times, records); None for none."""
    if not messages:
        return None
    dtype = _record_dtype(type(messages[0][1]))
    names = dtype.names or ()
    rows = [tuple(getattr(m, f) for f in names) for _, m in messages]
    return np.array([r for r, _ in messages], dtype=np.int64), np.array(rows, dtype=dtype)


# The record header of LCM's log format: sync word, event number, timestamp (us), channel length, data length
# (big-endian).
EVENT_HEADER = struct.Struct(">IqqII")
EVENT_SYNC = 0xEDA1DA01
_SYNC_BYTES = EVENT_SYNC.to_bytes(4, "big")


def parse_events(buf: bytes, pos: int = 0) -> tuple[list[tuple[int, str, bytes]], int]:
    """The whole events of an LCM log held in buf from pos: ([(timestamp us, channel, data)], where parsing
    stopped: at the end, or at an event that is not complete yet). Bytes that are not an event are skipped up to
    the next sync word, as LCM's own reader does. One read of the file and this loop replace LCM's reader, which
    makes two system calls per event (slow in the User-Mode Linux sandbox)."""
    events: list[tuple[int, str, bytes]] = []
    size = len(buf)
    while size - pos >= EVENT_HEADER.size:
        sync, _, stamp, chan_len, data_len = EVENT_HEADER.unpack_from(buf, pos)
        if sync != EVENT_SYNC:
            nxt = buf.find(_SYNC_BYTES, pos + 1)
            if nxt < 0:
                return events, max(pos, size - 3)  # a sync word may still be arriving
            pos = nxt
            continue
        chan_at = pos + EVENT_HEADER.size
        end = chan_at + chan_len + data_len
        if end > size:
            break
        events.append(
            (stamp, buf[chan_at : chan_at + chan_len].decode(errors="replace"), buf[chan_at + chan_len : end])
        )
        pos = end
    return events, pos


def read_log(path: Path, build_dir: Path | None = None, join: str | None = None) -> Telemetry:
    """Decodes an .lcmlog (LCM's own log format) into a Telemetry table. join: how truth meets the controller's
    periods ("utime" or "receive"); None guesses it from the log (see _choose_join)."""
    types = lcmtypes.load_types(build_dir)
    status: list[tuple[int, bytes]] = []
    truth: list[tuple[int, bytes]] = []
    counts: dict[str, int] = {}
    bus: dict[str, Any] = {}
    errors = 0
    events, _ = parse_events(path.read_bytes())
    for stamp, channel, data in events:
        counts[channel] = counts.get(channel, 0) + 1
        if channel == CH_STATUS:
            status.append((stamp, data))
        elif channel == CH_TRUTH:
            truth.append((stamp, data))
        elif channel == CH_BUS:
            try:
                msg = types.bus_stats_t.decode(data)
                bus[msg.node] = msg
            except ValueError:
                errors += 1  # wrong fingerprint or truncated: another type version on that channel
    s_recv, s_rec, s_errors = _decode_all(types.controller_status_t, status)
    t_recv, t_rec, t_errors = _decode_all(types.plant_truth_t, truth)
    return _table(
        (s_recv, s_rec) if s_rec.size else None,
        (t_recv, t_rec) if t_rec.size else None,
        counts=counts,
        decode_errors=errors + s_errors + t_errors,
        bus_stats=bus,
        join=join,
    )


def _choose_join(s_recv: np.ndarray, s_ut: np.ndarray, t_recv: np.ndarray, t_ut: np.ndarray) -> str:
    """'utime' when the plant's and the controller's clocks agree (lockstep, or started together), else 'receive'.

    A guess from receive times, for logs of unknown origin: in a loaded sandbox a lockstep run's receive times
    can lag by more than 1.5 periods of plant time, so a caller that knows the time mode passes join instead."""
    s_recv, s_ut, t_recv, t_ut = (a.astype(float) for a in (s_recv, s_ut, t_recv, t_ut))
    idx = np.clip(np.searchsorted(t_recv, s_recv), 0, t_recv.size - 1)
    offset = np.median(t_ut[idx] - s_ut)
    period = np.median(np.diff(s_ut)) if s_ut.size > 1 else 10000.0
    return "utime" if abs(offset) <= 1.5 * period else "receive"


def build(
    status: list[tuple[int, Any]],
    truth: list[tuple[int, Any]],
    counts: dict[str, int] | None = None,
    decode_errors: int = 0,
    bus_stats: dict[str, Any] | None = None,
    join: str | None = None,
) -> Telemetry:
    """Table from (receive time us, message) pairs of controller_status_t and plant_truth_t."""
    return _table(_records(status), _records(truth), counts, decode_errors, bus_stats, join)


def _column(records: np.ndarray, fld: str) -> np.ndarray:
    """One field as floats, exactly as float(message.field) gives it (a boolean 0 or 1)."""
    return np.asarray(records[fld]).astype(float)


def _table(
    status: tuple[np.ndarray, np.ndarray] | None,
    truth: tuple[np.ndarray, np.ndarray] | None,
    counts: dict[str, int] | None = None,
    decode_errors: int = 0,
    bus_stats: dict[str, Any] | None = None,
    join: str | None = None,
) -> Telemetry:
    """build()'s table from (receive times, records) of controller_status_t and plant_truth_t."""
    if status is None:
        raise ValueError(f"the log holds no {CH_STATUS} messages: nothing to analyse")
    s_recv, s_rec = status
    # Ordered by controller time (stable: log order among equals); a period that appears twice (a concatenated
    # log) keeps its last record.
    order = np.argsort(s_rec["utime"], kind="stable")
    s_recv, s_rec = s_recv[order], s_rec[order]
    ut = s_rec["utime"]
    last = np.append(ut[1:] != ut[:-1], True) if ut.size else np.zeros(0, dtype=bool)
    s_recv, s_rec = s_recv[last], s_rec[last]
    n = int(s_rec.size)
    layout = columns()
    cols: dict[str, np.ndarray] = {"t": s_rec["utime"].astype(float) / 1e6}
    for col, fld in layout.status:
        cols[col] = _column(s_rec, fld)
    if join is None:
        join = "none" if truth is None else _choose_join(s_recv, s_rec["utime"], truth[0], truth[1]["utime"])
    elif join not in ("utime", "receive"):
        raise ValueError(f"join = {join!r}: must be 'utime' or 'receive'")
    if truth is None:
        join = "none"
    for col, _ in layout.truth:
        cols[col] = np.full(n, np.nan)
    truth_t = np.zeros(0)
    max_h1 = max_h2 = float("nan")
    if truth is not None:
        t_recv, t_rec = truth
        key = t_recv if join == "receive" else t_rec["utime"]
        order = np.argsort(key, kind="stable")
        t_recv, t_rec = t_recv[order], t_rec[order]
        key_truth = (t_recv if join == "receive" else t_rec["utime"]).astype(float)
        key_status = (s_recv if join == "receive" else s_rec["utime"]).astype(float)
        period_us = float(np.median(np.diff(cols["t"]))) * 1e6 if n > 1 else 10000.0
        # The truth of the plant sample at or just before the period; none once the plant has stopped.
        idx = np.searchsorted(key_truth, key_status, side="right") - 1
        fresh = (idx >= 0) & (key_status - key_truth[np.clip(idx, 0, None)] <= 2.5 * period_us + 20000.0)
        for col, fld in layout.truth:
            values = _column(t_rec, fld)
            out = np.full(n, np.nan)
            out[fresh] = values[idx[fresh]]
            cols[col] = out
        truth_t = t_rec["utime"].astype(float) / 1e6
        max_h1 = float(max(t_rec["h1_cm"].tolist()))
        max_h2 = float(max(t_rec["h2_cm"].tolist()))
    return Telemetry(
        columns=cols,
        has_truth=truth is not None,
        join=join,
        counts=dict(counts or {}),
        decode_errors=decode_errors,
        bus_stats=dict(bus_stats or {}),
        truth_t=truth_t,
        truth_max_h1=max_h1,
        truth_max_h2=max_h2,
    )


def _cells(integer: bool, values: np.ndarray) -> list[str]:
    """One column's cells: 'nan' where not finite, integers as integers, floats with repr's round trip."""
    finite = np.isfinite(values).tolist()
    if integer:
        return [str(int(v)) if ok else "nan" for v, ok in zip(values.tolist(), finite, strict=True)]
    return [repr(v) if ok else "nan" for v, ok in zip(values.tolist(), finite, strict=True)]


def write_csv(tel: Telemetry, path: Path) -> None:
    """telemetry.csv: header row of columns().csv, one row per controller period, 'nan' where unknown.

    Formatted column by column (one list comprehension per column, not a Python call per cell)."""
    layout = columns()
    names = dbc.state_names()
    cells: list[list[str]] = []
    for col in layout.csv:
        if col == STATE_NAME:
            cells.append([names.get(int(v), f"UNKNOWN_{int(v)}") for v in tel["state"].tolist()])
        else:
            cells.append(_cells(col in layout.integers, np.asarray(tel[col], dtype=float)))
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(layout.csv)
        w.writerows(zip(*cells, strict=True))


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """The numeric columns of a telemetry.csv, in the file's order (state_name is dropped)."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        header = list(reader.fieldnames or [])
    return {c: np.array([float(r[c]) for r in rows], dtype=float) for c in header if c != STATE_NAME}
