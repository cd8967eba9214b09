"""The recordings ``hil calibrate`` fits: what the controller sees, as one uniform time series per run.

Two sources give the same series:

- an LCM log (``.lcmlog``) of ``hil run`` or of the controller on the real rig: per control period the command
  (controller_status_t q_cmd, 0 while pump_enable is off) and the levels as received (h1, h2). Plant truth, when
  the log has it (the emulator), is kept only to report against; the fit never reads it.
- a ``candump -l`` / ``-L`` log, decoded with the rig's DBC (protocol/tank_rig.dbc): PUMP_CMD FlowCmd (0 unless
  Enable is ON and Mode AUTO), LEVEL1/LEVEL2 Level (left out while NotReady, SensorFault, UnderRange or
  OverRange), PUMP_FB FlowAct. E2E fields are not checked: a frame the controller rejected is still a reading.

Time: sample k is at k dt from the record's first sample. The command of sample k holds over [k dt, (k+1) dt)
and the levels of sample k were measured at k dt: in a period the controller reads the levels the plant
sampled at that instant and sends the command the plant follows until the next (docs/sil.md, "One period").
In a candump log the controller's SYNC frames are the clock (``time="sync"``): a frame belongs to the sample
whose number is the number of periods before it, counted by the SYNC frames' 8-bit counter, so that frames candump
lost (under load) leave gaps instead of shifting the time; frames between two SYNC frames whose counters are not
consecutive are left out (their period is unknown), and more than 255 periods lost in a row cannot be seen. This
holds for lockstep logs (whose timestamps are wall clock, not plant time) and for real-time ones; ``time="stamp"``
uses the timestamps instead (a bus without SYNC).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import dbc

_CANDUMP_LINE = re.compile(r"^\s*\((\d+(?:\.\d+)?)\)\s+(\S+)\s+([0-9A-Fa-f]{1,8})#([0-9A-Fa-f]*)\s*$")
_FRAMES = ("SYNC", "PUMP_CMD", "LEVEL1", "LEVEL2", "PUMP_FB")


class DataError(ValueError):
    """A recording that cannot be calibrated from; the message names the file and the problem."""


@dataclass
class Record:
    """One run on a uniform grid of n samples every dt_s seconds."""

    name: str
    path: Path
    dt_s: float
    u: np.ndarray  # command, cm^3/s, held over each sample
    y1: np.ndarray  # level of tank 1 as measured, cm (NaN: none)
    y2: np.ndarray  # level of tank 2 as measured, cm (NaN: none)
    qfb: np.ndarray  # flow the drive reports (PUMP_FB), cm^3/s (NaN: none)
    t0_s: float = 0.0  # time of sample 0 in the log's own clock
    truth: dict[str, float] = field(default_factory=dict)  # the emulator's coefficients, if the log has truth

    @property
    def n(self) -> int:
        return int(self.u.size)

    def crop(self, t_from: float | None, t_to: float | None) -> Record:
        """The samples with t_from <= t < t_to (times from this record's sample 0)."""
        i0 = 0 if t_from is None else max(0, int(math.ceil(t_from / self.dt_s - 1e-9)))
        i1 = self.n if t_to is None else min(self.n, int(math.ceil(t_to / self.dt_s - 1e-9)))
        if i1 - i0 < 10:
            raise DataError(f"{self.path}: --from/--to leave {max(0, i1 - i0)} samples (need at least 10)")
        return Record(
            self.name,
            self.path,
            self.dt_s,
            self.u[i0:i1],
            self.y1[i0:i1],
            self.y2[i0:i1],
            self.qfb[i0:i1],
            self.t0_s + i0 * self.dt_s,
            dict(self.truth),
        )

    def trimmed(self) -> Record:
        """From the first sample at which both levels are known (the controller's first periods have none)."""
        ok = np.nonzero(np.isfinite(self.y1) & np.isfinite(self.y2))[0]
        if ok.size < 10:
            raise DataError(f"{self.path}: fewer than 10 samples with both levels measured")
        return self.crop(ok[0] * self.dt_s, None)


def _uniform(
    path: Path, t: np.ndarray, dt: float, series: dict[str, np.ndarray], hold: tuple[str, ...]
) -> dict[str, np.ndarray]:
    """Samples at times t (s) onto the grid k dt; the series in hold keep their last value over gaps."""
    k = np.rint((t - t[0]) / dt).astype(np.int64)
    if np.any(np.diff(k) < 0):
        order = np.argsort(k, kind="stable")
        k = k[order]
        series = {n: v[order] for n, v in series.items()}
    n = int(k[-1]) + 1
    if n > 50_000_000:
        raise DataError(f"{path}: {n} samples of {dt} s: the period or the time stamps are wrong")
    out: dict[str, np.ndarray] = {}
    for name, v in series.items():
        col = np.full(n, np.nan)
        col[k] = v  # a sample given twice keeps the last
        if name in hold:
            idx = np.where(np.isfinite(col), np.arange(n), -1)
            np.maximum.accumulate(idx, out=idx)
            col = np.where(idx >= 0, col[np.maximum(idx, 0)], 0.0)
        out[name] = col
    return out


def load_lcmlog(path: Path) -> Record:
    """A record from an LCM event log with TANK_CONTROLLER_STATUS (and TANK_PLANT_TRUTH, if any)."""
    from . import study_run, telemetry

    try:
        buf = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read: {exc.strerror}") from exc
    try:
        tel = study_run.decode_log(buf)
    except ValueError:
        try:
            tel = telemetry.read_log(path, join="utime")  # mixed message sizes: the per-message decoder
        except ValueError as exc:
            raise DataError(f"{path}: not a usable LCM log: {exc}") from exc
    t = tel["t"]
    if t.size < 10:
        raise DataError(f"{path}: {t.size} controller periods (need at least 10)")
    dt = round(float(np.median(np.diff(t))), 6)  # the controller's period, in whole microseconds like utime
    if not dt > 0:
        raise DataError(f"{path}: the controller periods have no positive spacing")
    u = np.where(tel["pump_enable"] > 0, tel["q_cmd"], 0.0)
    cols = _uniform(path, t, dt, {"u": u, "y1": tel["h1"], "y2": tel["h2"], "qfb": tel["q_pump_fb"]}, ("u",))
    truth: dict[str, float] = {}
    if tel.has_truth:
        for name in ("a1", "a2", "a3"):
            v = tel[name][np.isfinite(tel[name])]
            if v.size and float(np.ptp(v)) == 0.0:
                truth[name] = float(v[0])
    return Record(path.stem, path, dt, cols["u"], cols["y1"], cols["y2"], cols["qfb"], float(t[0]), truth)


def load_candump(path: Path, period_s: float, time_base: str = "sync") -> Record:
    """A record from a candump log (``candump -l`` or ``-L``), decoded with protocol/tank_rig.dbc."""
    if time_base not in ("sync", "stamp"):
        raise DataError(f"--time {time_base}: allowed: sync, stamp")
    db = dbc.database()
    ids = {db.get_message_by_name(n).frame_id: n for n in _FRAMES}
    msgs = {n: db.get_message_by_name(n) for n in _FRAMES}
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise DataError(f"{path}: cannot read: {exc.strerror}") from exc
    syncs = 0  # the sample a frame belongs to: periods since the first SYNC, plus 1 after it
    last_counter: int | None = None
    pending: list[tuple[str, float]] = []
    lost = 0  # frames left out because SYNC frames around them were lost
    stamp0: float | None = None
    rows: dict[str, list[tuple[float, float]]] = {"u": [], "y1": [], "y2": [], "qfb": []}
    bad = 0
    parsed = 0
    for line in lines:
        m = _CANDUMP_LINE.match(line)
        if m is None:
            if line.strip():
                bad += 1
            continue
        parsed += 1
        stamp = float(m.group(1))
        if stamp0 is None:
            stamp0 = stamp
        name = ids.get(int(m.group(3), 16))
        if name is None:
            continue
        if name == "SYNC":
            # The SYNC counter (the period's low 8 bits), not the count of SYNC frames: a candump that drops frames
            # under load (seen in the sandbox: 8 % of them) loses samples, not time.
            payload = bytes.fromhex(m.group(4))
            if not payload:
                bad += 1
                continue
            counter = payload[0]
            gap = 1 if last_counter is None else (counter - last_counter) % 256
            if gap == 1:
                for key, value in pending:
                    rows[key].append((syncs * period_s, value))
            else:
                lost += len(pending)  # SYNC frames lost before this one: which period these belong to is unknown
            pending.clear()
            syncs += gap
            last_counter = counter
            continue
        try:
            decoded = msgs[name].decode(bytes.fromhex(m.group(4)), decode_choices=False)
            sig = {k: float(v) for k, v in dict(decoded).items()}  # type: ignore[arg-type]
        except (ValueError, KeyError, TypeError):
            bad += 1
            continue
        item: tuple[str, float] | None = None
        if name == "PUMP_CMD":
            on = int(sig["Enable"]) == 1 and int(sig["Mode"]) == 0
            item = ("u", float(sig["FlowCmd"]) if on else 0.0)
        elif name == "PUMP_FB":
            item = ("qfb", float(sig["FlowAct"]))
        elif not (sig["NotReady"] or sig["SensorFault"] or sig["UnderRange"] or sig["OverRange"]):
            item = ("y1" if name == "LEVEL1" else "y2", float(sig["Level"]))
        if item is None:
            continue
        if time_base == "sync":
            pending.append(item)  # kept when the next SYNC follows the last one without a gap
        else:
            rows[item[0]].append((stamp - stamp0, item[1]))
    for key, value in pending:
        rows[key].append((syncs * period_s, value))
    if parsed == 0:
        raise DataError(f"{path}: no candump lines ('(TIME) IFACE ID#DATA'): not a candump -l/-L log")
    if time_base == "sync" and syncs == 0:
        raise DataError(f"{path}: no SYNC frames: use --time stamp for a bus without the controller's SYNC")
    if not rows["u"] or not rows["y1"] or not rows["y2"]:
        missing = [n for n, k in (("PUMP_CMD", "u"), ("LEVEL1", "y1"), ("LEVEL2", "y2")) if not rows[k]]
        raise DataError(f"{path}: no {', '.join(missing)} frames")
    times = np.array(sorted({w for v in rows.values() for w, _ in v}))
    series: dict[str, np.ndarray] = {}
    for key, v in rows.items():
        col = np.full(times.size, np.nan)
        if v:
            w = np.array(v)
            col[np.searchsorted(times, w[:, 0])] = w[:, 1]
        series[key] = col
    cols = _uniform(path, times, period_s, series, ("u",))
    # The grid starts at the first frame's sample, which is sample 0 of the SYNC clock only if a frame was there.
    return Record(path.stem, path, period_s, cols["u"], cols["y1"], cols["y2"], cols["qfb"], float(times[0]))


def load(path: Path, period_s: float = 0.01, time_base: str = "sync") -> Record:
    """An LCM log or a candump log, told apart by their content (LCM logs start with its sync word)."""
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    with path.open("rb") as f:
        head = f.read(4)
    if head == b"\xed\xa1\xda\x01":
        return load_lcmlog(path)
    return load_candump(path, period_s, time_base)
