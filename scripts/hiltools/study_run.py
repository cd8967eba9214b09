"""One run of a study (``hil sweep``): tank-sil (or a sandboxed HIL run), the metrics, one flat table row.

Per-run cost matters (a study has thousands of runs, docs/studies.md "Speed"), so a SIL run here does less than
``hil run --sil``: tank-sil writes no LCM event log and no bus log, only the encoded status and truth messages back
to back (``--status-records``, ``--truth-records``, in memory under /dev/shm), which NumPy reads as structured
arrays in one step (``decode_records``; the same table as telemetry.read_log, which a test checks), the metrics are
analysis.analyse's (the very metrics.json object) and nothing is plotted. A HIL run's LCM event log is decoded in
bulk likewise (``decode_log``). A HIL run (``--hil``) goes
through ``hil run`` in its sandbox and reads the run folder's metrics.json and run.lcmlog.

Everything a worker needs travels in a ``RunTask`` (the scenario as an object, the build folder), so the same
function runs in a local process pool and on a Dask worker.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import analysis, lcmtypes, sil, telemetry
from .lcmtypes import CH_STATUS, CH_TRUTH
from .scenario import Scenario

# Binaries whose content makes a row: SIL needs tank-sil; HIL the two processes.
SIL_BINARIES = ("tank-sil",)
HIL_BINARIES = ("tank-plant", "tank-controller")
# The per-run trajectory kept for the envelope plots: true H2 (and H1) every this many seconds of plant time.
TRAJECTORY_STEP_S = 0.5
_LCM_SYNC = 0xEDA1DA01
_HEADER = 28  # sync (4), event number (8), timestamp (8), channel length (4), data length (4)
_NUMPY_TYPES = {
    "int8_t": "i1",
    "boolean": "i1",
    "byte": "u1",
    "int16_t": ">i2",
    "int32_t": ">i4",
    "int64_t": ">i8",
    "float": ">f4",
    "double": ">f8",
}
SIL_TIMEOUT_S = 600.0


class RunFailed(RuntimeError):
    """A run that gave no table (tank-sil refused or crashed, no telemetry); the message says why."""


@dataclass(frozen=True)
class RunTask:
    """One run as a worker gets it."""

    index: int  # position in the study's run list (the table's order)
    key: str  # hash of the run's parameters (study.run_key)
    params: dict[str, Any]  # parameter name -> value, as the table shows them
    scenario: Scenario  # the base scenario with the run's parameters applied
    build_dir: Path
    binaries: dict[str, str]  # name -> sha256 the client expects (a worker with others is refused)
    pump_gain: float = 1.0  # the study's pump gain (volumes the plant reports are scaled back by it)
    scenario_text: str = ""  # the same scenario as a TOML file (what a HIL run is given)
    hil: bool = False
    out_dir: Path | None = None  # HIL: the run folder
    trajectory_step_s: float = TRAJECTORY_STEP_S


@dataclass
class RunResult:
    index: int
    key: str
    row: dict[str, Any]
    trajectory: dict[str, list[float]] = field(default_factory=dict)


@functools.cache
def _sha256(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def binary_hashes(build_dir: Path, hil: bool = False) -> dict[str, str]:
    """sha256 of each binary a run needs (tank-sil, or tank-plant and tank-controller for HIL)."""
    out: dict[str, str] = {}
    for name in HIL_BINARIES if hil else SIL_BINARIES:
        path = build_dir / "bin" / name
        try:
            st = path.stat()
        except OSError as exc:
            raise RunFailed(f"missing executable {path}: build it with scripts/setup ({exc.strerror})") from exc
        out[name] = _sha256(str(path), st.st_size, st.st_mtime_ns)
    return out


class BinaryMismatch(RuntimeError):
    """A worker whose binaries are not the client's: its rows would not be the study's."""


def check_binaries(task: RunTask) -> dict[str, str]:
    have = binary_hashes(task.build_dir, task.hil)
    if have != task.binaries:
        diff = ", ".join(
            f"{n}: worker {have.get(n, '?')[:12]} vs client {task.binaries.get(n, '?')[:12]}"
            for n in sorted(set(have) | set(task.binaries))
            if have.get(n) != task.binaries.get(n)
        )
        raise BinaryMismatch(
            f"worker {os.uname().nodename} pid {os.getpid()} has other binaries in {task.build_dir}/bin ({diff}); "
            "build the same commit there, or give it the client's build folder"
        )
    return have


# ---- bulk decoding of an LCM event log ------------------------------------------------------------------------


@functools.cache
def _dtype(type_name: str) -> np.dtype[Any]:
    """The big-endian record of a fixed-size LCM type (fingerprint first), from the generated Python type."""
    lcm_type = getattr(lcmtypes.load_types(), type_name)
    fields: list[tuple[str, str]] = [("_fingerprint", ">u8")]
    for name, typ, dims in zip(lcm_type.__slots__, lcm_type.__typenames__, lcm_type.__dimensions__, strict=True):
        if dims is not None or typ not in _NUMPY_TYPES:
            raise RuntimeError(f"{type_name}.{name}: {typ} {dims}: not a fixed-size field (study_run.decode_log)")
        fields.append((name, _NUMPY_TYPES[typ]))
    return np.dtype(fields)


def _fingerprint(type_name: str) -> int:
    return int.from_bytes(getattr(lcmtypes.load_types(), type_name)._get_packed_fingerprint(), "big")


def _events(buf: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(header offset, channel length, data length, receive timestamp) of every event, in file order."""
    a = np.frombuffer(buf, dtype=np.uint8)
    n = a.size
    if n < _HEADER:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty, empty
    # Candidates: every offset holding the sync word; the chain from offset 0 picks the real ones.
    cand = np.nonzero(a[: n - _HEADER + 1] == 0xED)[0].astype(np.int64)
    cand = cand[(a[cand + 1] == 0xA1) & (a[cand + 2] == 0xDA) & (a[cand + 3] == 0x01)]

    def be32(off: np.ndarray) -> np.ndarray:
        out: np.ndarray = a[off].astype(np.int64) << 24
        out |= a[off + 1].astype(np.int64) << 16
        out |= a[off + 2].astype(np.int64) << 8
        out |= a[off + 3].astype(np.int64)
        return out

    def be64(off: np.ndarray) -> np.ndarray:
        out: np.ndarray = a[off[:, None] + np.arange(8)].copy().view(">i8").reshape(-1)
        return out

    chlen = be32(cand + 20)
    dlen = be32(cand + 24)
    nxt = cand + _HEADER + chlen + dlen
    if cand.size and cand[0] == 0 and nxt[-1] == n and np.array_equal(nxt[:-1], cand[1:]):
        sel = np.arange(cand.size)  # every candidate is an event (the usual case: no sync word inside data)
    else:
        following = dict(zip(cand.tolist(), nxt.tolist(), strict=True))
        chain: list[int] = []
        off = 0
        while off < n:
            if off not in following:
                raise ValueError(f"LCM log: no event at byte {off} (truncated or not an LCM log)")
            chain.append(off)
            off = following[off]
        if off != n:
            raise ValueError("LCM log: the last event runs past the end of the file (truncated)")
        sel = np.searchsorted(cand, np.array(chain, dtype=np.int64))
    return cand[sel], chlen[sel], dlen[sel], be64(cand[sel] + 12)


def _windows(buf: bytes, size: int) -> np.ndarray:
    """Every size-byte window of buf as a row (a view: indexing it with offsets copies just those rows)."""
    a = np.frombuffer(buf, dtype=np.uint8)
    return np.lib.stride_tricks.as_strided(a, shape=(a.size - size + 1, size), strides=(1, 1), writeable=False)


def _check_fingerprints(rec: np.ndarray, type_name: str, what: str) -> np.ndarray:
    if rec.size and np.any(rec["_fingerprint"] != np.uint64(_fingerprint(type_name))):
        raise ValueError(f"{what}: {type_name} with a wrong fingerprint (another type version?)")
    return rec


def _records(buf: bytes, data_off: np.ndarray, size: int, type_name: str) -> np.ndarray:
    dt = _dtype(type_name)
    if size != dt.itemsize:
        raise ValueError(f"LCM log: {type_name} of {size} bytes, expected {dt.itemsize} (another type version?)")
    return _check_fingerprints(_windows(buf, size)[data_off].view(dt).reshape(-1), type_name, "LCM log")


def _record_array(buf: bytes, type_name: str, what: str) -> np.ndarray:
    dt = _dtype(type_name)
    if len(buf) % dt.itemsize:
        raise ValueError(f"{what}: {len(buf)} bytes, not a whole number of {dt.itemsize}-byte {type_name} (truncated?)")
    return _check_fingerprints(np.frombuffer(buf, dtype=dt), type_name, what)


def decode_records(status: bytes, truth: bytes) -> telemetry.Telemetry:
    """The Telemetry of tank-sil's --status-records and --truth-records (encoded messages back to back), as
    decode_log gives it for the LCM event log of the same run (counts: those two channels only)."""
    st = _record_array(status, "controller_status_t", "status records")
    if not st.size:
        raise ValueError(f"no {CH_STATUS} messages: nothing to analyse")
    tr = _record_array(truth, "plant_truth_t", "truth records")
    counts = {CH_STATUS: int(st.size), **({CH_TRUTH: int(tr.size)} if tr.size else {})}
    return build_table(st, tr, counts)


def decode_log(buf: bytes) -> telemetry.Telemetry:
    """The Telemetry of an LCM event log held in memory, as telemetry.read_log(join="utime") gives it.

    Only the controller's status and the plant's truth are decoded (the analysis needs no bus statistics).
    """
    off, chlen, dlen, _ = _events(buf)
    channel = np.empty(off.size, dtype=object)
    counts: dict[str, int] = {}
    for c in np.unique(chlen).tolist():  # the channel names, one length at a time
        group = np.nonzero(chlen == c)[0]
        raw = _windows(buf, c)[off[group] + _HEADER]
        left = np.ones(group.size, dtype=bool)
        while np.any(left):  # one pass per distinct name: the first undecided event's name, matched in bulk
            first = int(np.argmax(left))
            same = left & np.all(raw == raw[first], axis=1)
            name = raw[first].tobytes().decode(errors="replace")
            channel[group[same]] = name
            counts[name] = counts.get(name, 0) + int(np.count_nonzero(same))
            left &= ~same
    data = off + _HEADER + chlen
    is_status = channel == CH_STATUS
    is_truth = channel == CH_TRUTH
    if not np.any(is_status):
        raise ValueError(f"the log holds no {CH_STATUS} messages: nothing to analyse")
    st = _records(buf, data[is_status], int(dlen[is_status][0]), "controller_status_t")
    tr = (
        _records(buf, data[is_truth], int(dlen[is_truth][0]), "plant_truth_t")
        if np.any(is_truth)
        else np.zeros(0, dtype=_dtype("plant_truth_t"))
    )
    return build_table(st, tr, counts)


def build_table(st: np.ndarray, tr: np.ndarray, counts: dict[str, int]) -> telemetry.Telemetry:
    """telemetry.build's table (join by utime) from structured arrays of status and truth records."""
    # Sorted by utime; a period logged twice keeps its last record (as telemetry.build).
    if np.any(np.diff(st["utime"]) < 0):
        st = st[np.argsort(st["utime"], kind="stable")]
    last = np.ones(st.size, dtype=bool)
    last[:-1] = st["utime"][1:] != st["utime"][:-1]
    if not np.all(last):
        st = st[last]
    n = st.size
    layout = telemetry.columns()
    cols: dict[str, np.ndarray] = {"t": st["utime"].astype(float) / 1e6}
    for col, fld in layout.status:
        cols[col] = st[fld].astype(float)
    join = "utime" if tr.size else "none"
    truth_t = np.zeros(0)
    max_h1 = max_h2 = float("nan")
    if tr.size:
        if np.any(np.diff(tr["utime"]) < 0):
            tr = tr[np.argsort(tr["utime"], kind="stable")]
        key_truth = tr["utime"].astype(float)
        key_status = st["utime"].astype(float)
        period_us = float(np.median(np.diff(cols["t"]))) * 1e6 if n > 1 else 10000.0
        idx = np.searchsorted(key_truth, key_status, side="right") - 1
        fresh = (idx >= 0) & (key_status - key_truth[np.clip(idx, 0, None)] <= 2.5 * period_us + 20000.0)
        for col, fld in layout.truth:
            values = tr[fld].astype(float)
            out = np.full(n, np.nan)
            out[fresh] = values[idx[fresh]]
            cols[col] = out
        truth_t = tr["utime"].astype(float) / 1e6
        max_h1 = float(np.max(tr["h1_cm"]))
        max_h2 = float(np.max(tr["h2_cm"]))
    else:
        for col, _ in layout.truth:
            cols[col] = np.full(n, np.nan)
    return telemetry.Telemetry(
        columns=cols,
        has_truth=bool(tr.size),
        join=join,
        counts=counts,
        truth_t=truth_t,
        truth_max_h1=max_h1,
        truth_max_h2=max_h2,
    )


# ---- a run ----------------------------------------------------------------------------------------------------


STATUS_RECORDS = "status.rec"
TRUTH_RECORDS = "truth.rec"


def sil_command(task: RunTask, events_dir: Path) -> list[str]:
    """tank-sil's command line for the task (hil run --sil's) writing the status and truth records into
    events_dir (STATUS_RECORDS, TRUTH_RECORDS), no LCM log and no bus log."""
    s = task.scenario
    events: dict[str, Path | None] = {}
    for process in ("plant", "controller"):
        if s.events_for(process):
            path = events_dir / f"{process}.events"
            path.write_text(s.events_file_text(process))
            events[process] = path
        else:
            events[process] = None
    cmd = sil.command(task.build_dir / "bin" / "tank-sil", s, events_dir, events)
    i = cmd.index("--lcm-log")
    del cmd[i : i + 4]  # --lcm-log FILE --bus-log FILE (sil.command puts them last)
    status, truth = events_dir / STATUS_RECORDS, events_dir / TRUTH_RECORDS
    return cmd + ["--status-records", str(status), "--truth-records", str(truth), "--quiet"]


def _tail(text: str, lines: int = 6) -> str:
    return " | ".join(x for x in text.strip().splitlines()[-lines:])


def run_sil(task: RunTask) -> tuple[telemetry.Telemetry, dict[str, Any]]:
    tmp = Path(tempfile.mkdtemp(prefix="study-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None))
    try:
        cmd = sil_command(task, tmp)
        try:
            proc = subprocess.run(cmd, capture_output=True, stdin=subprocess.DEVNULL, timeout=SIL_TIMEOUT_S)
        except subprocess.TimeoutExpired as exc:
            raise RunFailed(f"tank-sil did not finish within {SIL_TIMEOUT_S:g} s") from exc
        except OSError as exc:
            raise RunFailed(f"cannot start {cmd[0]}: {exc.strerror}") from exc
        status = (tmp / STATUS_RECORDS).read_bytes() if (tmp / STATUS_RECORDS).exists() else b""
        truth = (tmp / TRUTH_RECORDS).read_bytes() if (tmp / TRUTH_RECORDS).exists() else b""
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    err = proc.stderr.decode(errors="replace")
    if proc.returncode == sil.EXIT_USAGE:
        raise RunFailed(f"tank-sil refused the run (exit status 2): {_tail(err)}")
    info: dict[str, Any] = {"exit_status": proc.returncode}
    if proc.returncode != 0:
        info["problem"] = f"tank-sil exit status {proc.returncode}: {_tail(err)}"
    if not status:
        raise RunFailed(f"tank-sil wrote no telemetry (exit status {proc.returncode}): {_tail(err)}")
    try:
        tel = decode_records(status, truth)
    except ValueError as exc:
        raise RunFailed(f"telemetry: {exc}") from exc
    return tel, info


def run_hil(task: RunTask) -> tuple[telemetry.Telemetry, dict[str, Any]]:
    """A lockstep HIL run through ``hil run`` (it finds its sandbox itself), its LCM log decoded as for SIL."""
    assert task.out_dir is not None
    out = task.out_dir
    out.mkdir(parents=True, exist_ok=True)
    scen = out / "scenario.toml"
    scen.write_text(task.scenario_text)
    cmd = [str(lcmtypes.REPO / "scripts" / "hil"), "run", str(scen), "--out", str(out), "--no-progress"]
    cmd += ["--build-dir", str(task.build_dir)]
    with (out / "hil.log").open("wb") as log:
        proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    log_path = out / "run.lcmlog"
    if not log_path.exists():
        raise RunFailed(f"hil run wrote no run.lcmlog (exit status {proc.returncode}); log: {out / 'hil.log'}")
    tel = decode_log(log_path.read_bytes())
    info: dict[str, Any] = {"exit_status": proc.returncode}
    if proc.returncode != 0:
        info["problem"] = f"hil run exit status {proc.returncode}; log: {out / 'hil.log'}"
    return tel, info


def _put(row: dict[str, Any], prefix: str, obj: dict[str, Any], skip: tuple[str, ...] = ()) -> None:
    for k, v in obj.items():
        if k in skip or isinstance(v, (dict, list)):
            continue
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        row[f"{prefix}{k}"] = v


def flatten(metrics: dict[str, Any], pump_gain: float) -> dict[str, Any]:
    """The metrics.json object as one flat row: step{k}_*, dist{k}_*, the states and the levels."""
    row: dict[str, Any] = {"signal": metrics["signal"], "periods": metrics["periods"]}
    for k, s in enumerate(metrics["steps"], 1):
        _put(row, f"step{k}_", s)
    for k, d in enumerate(metrics["disturbances"], 1):
        _put(row, f"dist{k}_", d)
    st = metrics["states"]
    _put(row, "", st)
    row["tripped"] = st["first_safe_t"] is not None
    row["safe_cause_names"] = lcmtypes.describe_faults(int(st["safe_cause"])) if row["tripped"] else ""
    row["faults_in_operation"] = lcmtypes.describe_faults(int(st["fault_bits_in_operation"]))
    lv = dict(metrics["levels"])
    for name in ("spilled1_cm3", "spilled2_cm3"):
        # The pump gain is emulated by scaling the plant's flows (study.py), which scales its volumes too.
        if lv.get(name) is not None:
            lv[name] = float(lv[name]) * pump_gain
    _put(row, "", lv, skip=("has_truth", "last_truth_t"))
    row["spilled"] = bool((lv.get("spilled1_cm3") or 0.0) > 0.0 or (lv.get("spilled2_cm3") or 0.0) > 0.0)
    return row


def trajectory(tel: telemetry.Telemetry, step_s: float) -> dict[str, list[float]]:
    """True H2 and H1 (measured when there is no truth) at every step_s of plant time, float32 precision."""
    t = tel["t"]
    if t.size == 0:
        return {"t": [], "h2": [], "h1": []}
    grid = np.arange(0.0, float(t[-1]) + 1e-9, step_s)
    idx = np.clip(np.searchsorted(t, grid - 1e-9), 0, t.size - 1)
    h2 = tel["true_h2"] if tel.has_truth else tel["h2"]
    h1 = tel["true_h1"] if tel.has_truth else tel["h1"]

    def r(x: np.ndarray) -> list[float]:
        return [float(v) for v in x.astype(np.float32)]

    return {"t": r(grid), "h2": r(h2[idx]), "h1": r(h1[idx])}


def execute(task: RunTask) -> RunResult:
    """Runs one task on this worker and returns its row (a failed run is a row with an error, not an exception;
    a worker with other binaries raises BinaryMismatch)."""
    hashes = check_binaries(task)
    row: dict[str, Any] = {"run": task.index, "key": task.key, **task.params}
    for name, digest in hashes.items():
        row[f"sha256_{name}"] = digest
    traj: dict[str, list[float]] = {}
    try:
        tel, info = run_hil(task) if task.hil else run_sil(task)
        metrics = analysis.analyse(tel, task.scenario)
        row["error"] = info.get("problem", "")
        row.update(flatten(metrics, task.pump_gain))
        traj = trajectory(tel, task.trajectory_step_s)
    except RunFailed as exc:
        row["error"] = str(exc)
    return RunResult(task.index, task.key, row, traj)


def execute_many(tasks: list[RunTask]) -> list[RunResult]:
    """A batch of tasks on one worker (fewer round trips for short runs)."""
    return [execute(t) for t in tasks]


def dumps(result: RunResult) -> str:
    return json.dumps({"row": result.row, "trajectory": result.trajectory}, separators=(",", ":"))
