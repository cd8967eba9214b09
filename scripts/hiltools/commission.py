"""``hil commission``: from the first power-up to a rig config the controller loads (docs/real-rig.md).

Steps, each a section of the report:

a. bus: state, bit rate and error counters from ``ip -details -statistics -json link show IFACE``;
b. nodes: heartbeats (NMT state, fault flag, period) of every node of the DBC, and what each announces in its
   NODE_INFO (protocol version and layout hash; asked for with our own NODE_INFO_CONTROLLER);
c. handshake: every NODE_INFO must carry the DBC's VERSION major and the hash of its frame layout (a node that
   sends none, e.g. a third-party one, is reported, not failed), and every frame a node sends must be what
   protocol/tank_rig.dbc says (DLC, E2E CRC with the DBC's data ID, alive counter, signal ranges). With
   ``--profile cia401`` the module's CiA 301 identity object 0x1018 is read by SDO upload instead; with
   ``--profile vendor`` there is no handshake (the vendor's DBC has no version frame), and both stop after c;
d. a guided two-point calibration of both level sensors at two steady pump flows (the user reads the
   tanks' scales; ``--reference emulator`` takes the emulator's true levels from TANK_PLANT_TRUTH instead,
   ``--reference FILE`` the answers from a JSON file);
e. the pump curve: command steps, the flow each delivers from the volume balance of both tanks with the
   outlets known (docs/plant_model.md: Qp = A1 dH1/dt + A2 dH2/dt + a1 sqrt(H1) + a2 sqrt(H2); the connection
   a3 cancels), fitted through the drive's first-order lag, and the dead band by bisection;
f. the drive's command watchdog: tank-controller runs the pump in manual mode, is killed with SIGKILL, and
   the time until PUMP_FB reports the watchdog and the flow falls is measured.

commission itself drives PUMP_CMD and SYNC for d and e, with no controller on the bus (it refuses to start
when another node sends SYNC or PUMP_CMD): the calibration is what the controller's configuration still
lacks, its supervisor would judge uncalibrated readings, and the pump curve needs exact open-loop commands.
Time is counted in periods (SYNC): in lockstep (vcan only, the emulator in lockstep too) one period per
answered SYNC, in realtime one per period of wall clock.

The estimation functions at the top are pure (tests/python/hil/test_commission_math.py).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import dbc as _dbc

PERIOD_S = 0.01  # SYNC period; the controller's time.period default and the emulator's plant period
G_FLOW_DETECT_CM3S = 3.0  # a step delivering less is "no flow" (dead band)
TC_RANGE_S = (0.02, 10.0)

# --------------------------------------------------------------------------------------------------------------
# E2E profile 11 (docs/protocol.md): CRC-8 SAE J1850 over the data ID (low byte first) and bytes 1..DLC-1.


def crc8_j1850(data: bytes) -> int:
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def e2e_crc(data_id: int, payload: bytes) -> int:
    return crc8_j1850(bytes([data_id & 0xFF, (data_id >> 8) & 0xFF]) + payload[1:])


# --------------------------------------------------------------------------------------------------------------
# Pure estimation


def two_point(readings: tuple[float, float], levels: tuple[float, float]) -> tuple[float, float]:
    """(offset cm, gain) of a sensor reading gain * level + offset, from two (reading, true level) pairs."""
    (r1, r2), (h1, h2) = readings, levels
    if not abs(h2 - h1) >= 1.0:
        raise ValueError(f"the two calibration levels {h1:g} and {h2:g} cm must differ by at least 1 cm")
    gain = (r2 - r1) / (h2 - h1)
    if not 0.1 <= gain <= 10.0:
        raise ValueError(f"sensor gain {gain:.4g} outside 0.1 .. 10: readings {r1:g}, {r2:g} for {h1:g}, {h2:g} cm")
    return r1 - gain * h1, gain


def balance(
    t_s: np.ndarray, h1_cm: np.ndarray, h2_cm: np.ndarray, area1: float, area2: float, a1: float, a2: float
) -> np.ndarray:
    """Volume pumped since t_s[0] (cm^3): the volume gained in both tanks plus what left through the outlets
    (trapezoidal integral of a1 sqrt(H1) + a2 sqrt(H2)); the flow between the tanks cancels."""
    out = a1 * np.sqrt(np.maximum(h1_cm, 0.0)) + a2 * np.sqrt(np.maximum(h2_cm, 0.0))
    drained = np.concatenate(([0.0], np.cumsum(0.5 * (out[1:] + out[:-1]) * np.diff(t_s))))
    vol: np.ndarray = area1 * (h1_cm - h1_cm[0]) + area2 * (h2_cm - h2_cm[0]) + drained
    return vol


@dataclass
class StepFit:
    q_cm3s: float  # flow the drive settles at for this command
    q0_cm3s: float  # flow at the start of the step
    tc_s: float  # time constant of the drive (and the command's delay)
    rms_cm3: float  # residual of the volume fit
    samples: int


def _lag_regressors(tau: np.ndarray, tc: float) -> np.ndarray:
    lag = tc * (1.0 - np.exp(-tau / tc))
    return np.column_stack([np.ones_like(tau), lag, tau - lag])


def fit_step(tau_s: np.ndarray, volume_cm3: np.ndarray) -> StepFit:
    """Fits the pumped volume after a command step, V(tau) = b + Q0 L(tau) + Q (tau - L(tau)) with
    L = Tc (1 - exp(-tau / Tc)): a first-order drive that goes from Q0 to Q. Linear in (b, Q0, Q) for a given
    Tc; Tc by golden-section search on the residual."""
    if len(tau_s) < 20:
        raise ValueError(f"a step needs at least 20 samples (got {len(tau_s)})")

    def sse(tc: float) -> tuple[float, np.ndarray]:
        x = _lag_regressors(tau_s, tc)
        coef, *_ = np.linalg.lstsq(x, volume_cm3, rcond=None)
        r = volume_cm3 - x @ coef
        return float(r @ r), coef

    lo, hi = math.log(TC_RANGE_S[0]), math.log(min(TC_RANGE_S[1], float(tau_s[-1])))
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - inv_phi * (hi - lo), lo + inv_phi * (hi - lo)
    fc, fd = sse(math.exp(c))[0], sse(math.exp(d))[0]
    for _ in range(60):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - inv_phi * (hi - lo)
            fc = sse(math.exp(c))[0]
        else:
            lo, c, fc = c, d, fd
            d = lo + inv_phi * (hi - lo)
            fd = sse(math.exp(d))[0]
    tc = math.exp(0.5 * (lo + hi))
    s, coef = sse(tc)
    return StepFit(float(coef[2]), float(coef[1]), tc, math.sqrt(s / len(tau_s)), len(tau_s))


def cyclic_heartbeat_period(beats: Sequence[tuple[float, str]]) -> float | None:
    """The cyclic heartbeat period (s) of one node from its heartbeats (arrival time s, NMT state) in order.

    A node sends a heartbeat every cycle and one at once on boot-up and on every NMT state change, off the
    cycle's grid (plant_nmt.c, CiA 301). A heartbeat whose state differs from the one before (and the first
    one, whose predecessor is unknown) is such an on-change one: an interval that starts or ends at one is no
    cycle. The period is the median of the remaining intervals (one lost frame does not move it); None with
    no such interval."""
    cyclic = [i > 0 and beats[i][1] == beats[i - 1][1] for i in range(len(beats))]
    gaps = [beats[i][0] - beats[i - 1][0] for i in range(2, len(beats)) if cyclic[i] and cyclic[i - 1]]
    return float(np.median(gaps)) if gaps else None


def heartbeat_listen_s(cycles_s: Sequence[float], preop_s: float = 0.5) -> float:
    """How long to listen for the nodes' heartbeats: boot-up and PRE-OPERATIONAL (preop_s), then four cycles of
    the slowest node, so that cyclic_heartbeat_period has at least two intervals between cyclic heartbeats
    (the first cyclic one may come up to a cycle after the last state change). 1 s without a DBC cycle."""
    slowest = max((c for c in cycles_s if c > 0.0), default=0.0)
    return preop_s + 4.0 * slowest if slowest > 0.0 else 1.0


def monotonic_curve(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Measured (command, flow) points sorted by command, with the flow made non-decreasing (a pump curve is
    monotonic; a measured dip is noise) and at most 8 points (the emulator's pump.curve_* limit)."""
    pts = sorted(points)
    out: list[tuple[float, float]] = []
    best = 0.0
    for c, q in pts:
        best = max(best, q)
        out.append((c, best))
    while len(out) > 8:
        # Drop the interior point that a line through its neighbours predicts best.
        errs = [
            abs(
                out[i][1]
                - (
                    out[i - 1][1]
                    + (out[i][0] - out[i - 1][0]) * (out[i + 1][1] - out[i - 1][1]) / (out[i + 1][0] - out[i - 1][0])
                )
            )
            for i in range(1, len(out) - 1)
        ]
        del out[1 + int(np.argmin(errs))]
    return out


@dataclass
class BusInfo:
    iface: str
    kind: str  # "vcan", "can", ...
    virtual: bool
    operstate: str
    state: str | None = None  # ERROR-ACTIVE, ERROR-WARNING, ERROR-PASSIVE, BUS-OFF, STOPPED
    bitrate: int | None = None
    sample_point: float | None = None
    berr_tx: int | None = None
    berr_rx: int | None = None
    restarts: int | None = None
    bus_off: int | None = None
    error_passive: int | None = None
    error_warning: int | None = None
    rx_errors: int | None = None
    tx_errors: int | None = None
    rx_dropped: int | None = None

    def healthy(self) -> bool:
        return self.virtual or self.state in ("ERROR-ACTIVE", None)

    def summary(self) -> str:
        if self.virtual:
            return f"{self.iface}: {self.kind}, {self.operstate}: virtual, no bit rate and no error counters"
        br = f"{self.bitrate} bit/s" if self.bitrate else "bit rate not set"
        sp = f", sample point {self.sample_point:.3f}" if self.sample_point else ""
        return (
            f"{self.iface}: {self.kind}, {self.operstate}, {self.state}, {br}{sp}, error counters tx {self.berr_tx} "
            f"rx {self.berr_rx}, bus-off {self.bus_off}, restarts {self.restarts}, rx errors {self.rx_errors}, "
            f"tx errors {self.tx_errors}"
        )


def parse_ip_details(iface: str, text: str) -> BusInfo:
    """The interface's CAN details from the JSON of ``ip -details -statistics -json link show IFACE``."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{iface}: ip gave no JSON: {exc}") from None
    if not isinstance(data, list) or not data or not isinstance(data[0], dict):
        raise ValueError(f"{iface}: ip gave no link")
    link: dict[str, Any] = data[0]
    info = link.get("linkinfo", {})
    kind = str(info.get("info_kind", link.get("link_type", "unknown")))
    virtual = kind in ("vcan", "vxcan")
    bus = BusInfo(iface, kind, virtual, str(link.get("operstate", "UNKNOWN")))
    stats = link.get("stats64", link.get("stats", {}))
    if isinstance(stats, dict):
        rx, tx = stats.get("rx", {}), stats.get("tx", {})
        bus.rx_errors, bus.tx_errors, bus.rx_dropped = rx.get("errors"), tx.get("errors"), rx.get("dropped")
    if kind == "can":
        d = info.get("info_data", {})
        bus.state = d.get("state")
        bt = d.get("bittiming", {})
        bus.bitrate = bt.get("bitrate")
        bus.sample_point = float(bt["sample_point"]) if "sample_point" in bt else None
        berr = d.get("berr_counter", {})
        bus.berr_tx, bus.berr_rx = berr.get("tx"), berr.get("rx")
        xs = info.get("info_xstats", {})
        bus.restarts = xs.get("restarts")
        bus.bus_off, bus.error_passive, bus.error_warning = (
            xs.get("bus_off"),
            xs.get("error_passive"),
            xs.get("error_warning"),
        )
    elif not virtual:
        raise ValueError(f"{iface}: not a CAN interface (link kind '{kind}'); allowed: can, vcan, vxcan")
    return bus


def bus_info(iface: str) -> BusInfo:
    try:
        r = subprocess.run(
            ["ip", "-details", "-statistics", "-json", "link", "show", iface],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except FileNotFoundError:
        raise CommissionError("the 'ip' command (iproute2) is not installed") from None
    if r.returncode != 0:
        raise CommissionError(f"no interface {iface}: {r.stderr.strip()}")
    try:
        return parse_ip_details(iface, r.stdout)
    except ValueError as exc:
        raise CommissionError(str(exc)) from None


def dbc_layout_hash() -> str:
    """The 8 hex digits (32 bits) of the frame-layout hash that NODE_INFO carries: every frame's ID, name, DLC
    and signals (start, length, order, sign, scale, offset, range), nothing the comments or attributes change
    (protocol/tools/dbc_layout.py, which also generates it into the nodes' C)."""
    return f"{_dbc.layout_hash32():08x}"


def node_info_verdict(announced: tuple[int, int, int] | None) -> tuple[str, bool]:
    """(text, ok) for what a node announced in NODE_INFO, (major, minor, hash) or None: another major or hash
    fails (a node built from another DBC), another minor does not (compatible additions), none is a
    third-party node whose protocol cannot be checked."""
    if announced is None:
        return "no NODE_INFO (a third-party node? its protocol is not checked)", True
    major, minor, lhash = announced
    ours_major, ours_minor = _dbc.protocol_version()
    text = f"protocol {major}.{minor}, layout {lhash:08x}"
    if major != ours_major or lhash != _dbc.layout_hash32():
        return (
            f"{text}: tank_rig.dbc here is {ours_major}.{ours_minor}, layout {dbc_layout_hash()}: "
            "built from another DBC (update the node's firmware or this checkout)",
            False,
        )
    return text + (" (a newer minor: compatible)" if minor != ours_minor else ""), True


def sdo_upload_request(node_id: int, index: int, sub: int) -> tuple[int, bytes]:
    """(COB-ID, data) of a CiA 301 expedited SDO upload request (initiate upload, command 0x40)."""
    return 0x600 + node_id, bytes([0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])


def sdo_upload_answer(index: int, sub: int, data: bytes) -> int:
    """The value of an expedited upload answer to (index, sub); CommissionError for an abort, a segmented
    answer or an answer to another object."""
    if len(data) != 8 or data[1] | (data[2] << 8) != index or data[3] != sub:
        raise CommissionError(f"SDO answer {data.hex()} is not for 0x{index:04X} sub {sub}")
    value = int.from_bytes(data[4:8], "little")
    if data[0] == 0x80:
        raise CommissionError(f"SDO upload of 0x{index:04X} sub {sub} aborted: code 0x{value:08X}")
    if data[0] & 0xE2 != 0x42:
        raise CommissionError(f"SDO upload of 0x{index:04X} sub {sub}: not an expedited answer ({data[0]:#04x})")
    size = 4 - ((data[0] >> 2) & 0x3) if data[0] & 0x1 else 4
    return value & ((1 << (8 * size)) - 1)


# --------------------------------------------------------------------------------------------------------------
# The bus


class CommissionError(RuntimeError):
    """A step cannot go on; the message says why and what to do."""


class StopAfterHandshake(Exception):
    """Not an error: the profile has no further steps (the message says why)."""


@dataclass
class StreamCheck:
    name: str
    frames: int = 0
    dlc_errors: int = 0
    crc_errors: int = 0
    counter_errors: int = 0
    range_errors: int = 0
    last_counter: int | None = None


@dataclass
class NodeSeen:
    node: int
    name: str
    cycle_s: float = 0.0  # the DBC's GenMsgCycleTime of its heartbeat (0: none given)
    beats: list[tuple[float, str]] = field(default_factory=list)  # (period's time s, NMT state)
    nmt_state: str = "-"
    fault: bool = False
    emcy: list[str] = field(default_factory=list)
    info: tuple[int, int, int] | None = None  # NODE_INFO: (major, minor, layout hash)


class Rig:
    """The rig on python-can SocketCAN: PUMP_CMD and SYNC out, every frame in checked against the DBC."""

    def __init__(self, iface: str, lockstep: bool, lcm_url: str | None, want_truth: bool) -> None:
        import can  # noqa: PLC0415 (python-can is only needed on a bus)

        self.db = _dbc.database()
        self.bus = can.Bus(interface="socketcan", channel=iface, receive_own_messages=False)
        self.can = can
        self.lockstep = lockstep
        self.n = 0  # periods
        self.sync = 0
        self.cmd_counter = 0
        self.streams: dict[int, StreamCheck] = {}
        self.nodes: dict[int, NodeSeen] = {}
        node_names = self._node_names()
        for m in self.db.messages:
            if m.name.startswith("HEARTBEAT_"):
                nid = m.frame_id - 0x700
                self.nodes[nid] = NodeSeen(
                    nid,
                    node_names.get(nid, m.name.removeprefix("HEARTBEAT_")),
                    cycle_s=(m.cycle_time or 0) / 1000.0,
                )
        self.level: dict[int, tuple[float, bool]] = {}
        self.fb: dict[str, float] = {}
        self.fb_time_s = -1.0
        self.last_foreign_sync: int | None = None
        self.foreign_cmd_s: float | None = None
        self.foreign_cmd_wall: float | None = None
        # (t_s of the period it arrived in, h1, h2): the levels are steady while the truth is used, so its arrival
        # time is good enough, and it is the same in lockstep and realtime.
        self.truth: list[tuple[float, float, float]] = []
        self.lc: Any = None
        if want_truth:
            import lcm  # noqa: PLC0415

            from . import lcmtypes  # noqa: PLC0415

            self.truth_type = lcmtypes.load_types().plant_truth_t
            self.lc = lcm.LCM(lcm_url) if lcm_url else lcm.LCM()
            self.lc.subscribe(lcmtypes.CH_TRUTH, self._on_truth)
        self.t0_wall = time.monotonic()
        self._id_sync = self.db.get_message_by_name("SYNC").frame_id
        self._id_cmd = self.db.get_message_by_name("PUMP_CMD").frame_id
        self._id_fb = self.db.get_message_by_name("PUMP_FB").frame_id

    def _node_names(self) -> dict[int, str]:
        for m in self.db.messages:
            for s in m.signals:
                if s.name == "Node" and s.choices:
                    return {int(k): str(v) for k, v in s.choices.items()}
        return {}

    def close(self) -> None:
        self.bus.shutdown()

    @property
    def t_s(self) -> float:
        return self.n * PERIOD_S

    def _on_truth(self, channel: str, data: bytes) -> None:
        msg = self.truth_type.decode(data)
        self.truth.append((self.t_s, float(msg.h1_cm), float(msg.h2_cm)))

    def send(self, name: str, signals: dict[str, float]) -> None:
        m = self.db.get_message_by_name(name)
        names = [s.name for s in m.signals]
        if "CRC" in names:
            payload = bytearray(m.encode({"CRC": 0, "Counter": self.cmd_counter, **signals}))
            self.cmd_counter = (self.cmd_counter + 1) % 15
            payload[0] = e2e_crc(self._data_id(m), bytes(payload))
            data = bytes(payload)
        else:
            data = bytes(m.encode(signals))
        self.bus.send(self.can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False))

    @staticmethod
    def _data_id(m: Any) -> int:
        attrs = m.dbc.attributes if m.dbc is not None else {}
        return int(attrs["E2EDataID"].value) if "E2EDataID" in attrs else int(m.frame_id)

    def _check(self, frame: Any) -> dict[str, Any] | None:
        fid = int(frame.arbitration_id)
        try:
            m = self.db.get_message_by_frame_id(fid)
        except KeyError:
            return None
        st = self.streams.setdefault(fid, StreamCheck(m.name))
        st.frames += 1
        data = bytes(frame.data)
        if len(data) != m.length:
            st.dlc_errors += 1
            return None
        names = [s.name for s in m.signals]
        if "CRC" in names and data[0] != e2e_crc(self._data_id(m), data):
            st.crc_errors += 1
            return None
        try:
            decoded = m.decode(data, decode_choices=False, scaling=True)
            if not isinstance(decoded, dict):
                raise TypeError("not a signal dict")
            sig: dict[str, Any] = dict(decoded)
        except Exception:  # noqa: BLE001 (cantools raises several kinds for a frame it cannot decode)
            st.range_errors += 1
            return None
        for s in m.signals:
            v = sig.get(s.name)
            if isinstance(v, int | float) and (
                (s.minimum is not None and v < s.minimum - 1e-9) or (s.maximum is not None and v > s.maximum + 1e-9)
            ):
                st.range_errors += 1
                return None
        if "Counter" in names:
            c = int(sig["Counter"])
            if st.last_counter is not None and c == st.last_counter:
                st.counter_errors += 1
            st.last_counter = c
        return sig

    def _handle(self, frame: Any) -> bool:
        """Books a received frame; True for the PUMP_FB that answers our SYNC."""
        now_s = self.t_s
        sig = self._check(frame)
        if sig is None:
            return False
        fid = int(frame.arbitration_id)
        name = self.streams[fid].name
        if name.startswith("HEARTBEAT_"):
            node = self.nodes[fid - 0x700]
            states = _dbc.value_table(name, "State")
            node.nmt_state = states.get(int(sig["State"]), str(sig["State"]))
            node.beats.append((now_s, node.nmt_state))
            node.fault = bool(sig["Fault"])
        elif name.startswith("NODE_INFO_"):
            seen = self.nodes.get(int(sig["Node"]))
            if seen is not None:
                seen.info = (int(sig["ProtocolMajor"]), int(sig["ProtocolMinor"]), int(sig["LayoutHash"]))
        elif name.startswith("EMCY_"):
            sender = self.nodes.get(int(sig["Node"]))
            if sender is not None:
                sender.emcy.append(
                    f"t={now_s:.2f} s code 0x{int(sig['ErrorCode']):04x} severity {int(sig['Severity'])}"
                )
        elif name in ("LEVEL1", "LEVEL2"):
            ok = not (sig["UnderRange"] or sig["OverRange"] or sig["SensorFault"] or sig["NotReady"])
            self.level[1 if name == "LEVEL1" else 2] = (float(sig["Level"]), ok)
        elif name == "PUMP_FB":
            self.fb = {k: float(v) for k, v in sig.items()}
            self.fb_time_s = now_s
            return int(sig["SyncEcho"]) == self.sync
        elif name == "SYNC":
            self.last_foreign_sync = int(sig["Counter"])
        elif name == "PUMP_CMD":
            self.foreign_cmd_s = now_s
            self.foreign_cmd_wall = time.monotonic()
        return False

    def listen(self, wall_s: float, light: bool = False) -> None:
        """Receives without sending for wall_s of wall clock (another SYNC master would show up here). light:
        only SYNC, PUMP_CMD and PUMP_FB are looked at, so that a lockstep pair of C processes does not outrun
        us (their frames would queue up and we would see the past)."""
        end = time.monotonic() + wall_s
        while (left := end - time.monotonic()) > 0:
            frame = self.bus.recv(timeout=left)
            if frame is not None:
                self._handle_light(frame) if light else self._handle(frame)

    def _handle_light(self, frame: Any) -> None:
        fid = int(frame.arbitration_id)
        if fid == self._id_sync and len(frame.data) >= 1:
            self.last_foreign_sync = int(frame.data[0])
        elif fid == self._id_cmd:
            self.foreign_cmd_s = self.t_s
            self.foreign_cmd_wall = time.monotonic()
        elif fid == self._id_fb:
            self._handle(frame)

    def drain(self, quiet_s: float, max_s: float) -> None:
        """Light listening until nothing came for quiet_s (at most max_s): the queue holds only the present."""
        end = time.monotonic() + max_s
        while time.monotonic() < end:
            frame = self.bus.recv(timeout=quiet_s)
            if frame is None:
                return
            self._handle_light(frame)
        raise CommissionError(f"the bus did not fall silent within {max_s:g} s after the controller was killed")

    def sdo_upload(self, node_id: int, index: int, sub: int, timeout_s: float = 1.0) -> int:
        """An expedited SDO upload from CANopen node node_id (frames of the DBC that come meanwhile are
        booked); CommissionError for an abort or no answer within timeout_s of wall clock."""
        cob, data = sdo_upload_request(node_id, index, sub)
        self.bus.send(self.can.Message(arbitration_id=cob, data=data, is_extended_id=False))
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            frame = self.bus.recv(timeout=left)
            if frame is None:
                break
            if int(frame.arbitration_id) == 0x580 + node_id:
                return sdo_upload_answer(index, sub, bytes(frame.data))
            self._handle(frame)
        raise CommissionError(
            f"CiA 401 node {node_id}: no answer to the SDO upload of 0x{index:04X} sub {sub} within {timeout_s:g} s "
            "(module absent, wrong node id or bit rate?)"
        )

    def period(self, flow_cm3s: float | None, enable: bool = True) -> None:
        """One period: PUMP_CMD (unless flow is None), SYNC, then the frames until the PUMP_FB that answers it
        (lockstep) or until the period's end (realtime)."""
        if flow_cm3s is not None:
            self.send("PUMP_CMD", {"Enable": int(enable), "Mode": 0, "FlowCmd": round(max(flow_cm3s, 0.0), 2)})
        self.sync = (self.sync + 1) % 256
        self.send("SYNC", {"Counter": self.sync})
        self.n += 1
        if self.lockstep:
            end = time.monotonic() + 2.0
            while (left := end - time.monotonic()) > 0:
                frame = self.bus.recv(timeout=left)
                if frame is not None and self._handle(frame):
                    break
            else:
                raise CommissionError(
                    "no PUMP_FB answered SYNC within 2 s: is the drive (or tank-plant --time lockstep) on the bus?"
                )
        else:
            deadline = self.t0_wall + self.n * PERIOD_S
            while (left := deadline - time.monotonic()) > 0:
                frame = self.bus.recv(timeout=left)
                if frame is not None:
                    self._handle(frame)
        if self.lc is not None:
            while self.lc.handle_timeout(0) > 0:
                pass


# --------------------------------------------------------------------------------------------------------------
# The steps


@dataclass
class Options:
    iface: str
    lockstep: bool
    reference: str  # "ask", "emulator" or a JSON file
    lcm_url: str | None
    area1: float = 32.0
    area2: float = 32.0
    a1: float = 14.3
    a2: float = 14.3
    cal_flows: tuple[float, float] = (60.0, 110.0)
    steady_rate: float = 0.01
    settle_max_s: float = 300.0
    sample_s: float = 2.0
    pump_steps: tuple[float, ...] = (30.0, 60.0, 90.0, 120.0, 160.0, 200.0, 250.0, 300.0)
    dead_band_resolution: float = 0.2
    level_max: float = 24.0
    level_min: float = 2.0
    drive_timeout_s: float = 0.5
    kill_flow: float = 100.0
    controller: Path | None = None
    controller_config: Path | None = None
    skip_watchdog: bool = False
    profile: str = "native"  # rig.profile: native, cia401 or vendor (cia401 and vendor: steps a..c only)
    node_id: int = 32  # cia401: the module's node id (cia401.node_id)
    say: Callable[[str], None] = print


class Commissioning:
    def __init__(self, opts: Options) -> None:
        self.o = opts
        self.rig: Rig | None = None
        self.report: dict[str, Any] = {
            "when": _dt.datetime.now().isoformat(timespec="seconds"),
            "iface": opts.iface,
            "time": "lockstep" if opts.lockstep else "realtime",
        }
        self.cal: dict[int, tuple[float, float]] = {}  # tank -> (offset, gain)
        self.answers: list[float] = []
        if opts.reference not in ("ask", "emulator"):
            self.answers = _load_answers(Path(opts.reference))

    # -- helpers ---------------------------------------------------------------------------------------------
    def _level(self, tank: int) -> float | None:
        assert self.rig is not None
        got = self.rig.level.get(tank)
        if got is None or not got[1]:
            return None
        off, gain = self.cal.get(tank, (0.0, 1.0))
        return (got[0] - off) / gain

    def _run(self, flow: float, seconds: float, until: Callable[[], bool] | None = None) -> list[tuple[float, ...]]:
        """Commands flow for up to seconds (or until until() holds); rows (t, H1, H2, FlowAct) per period,
        calibrated levels, NaN for an unusable reading."""
        assert self.rig is not None
        rows: list[tuple[float, ...]] = []
        for _ in range(max(1, round(seconds / PERIOD_S))):
            self.rig.period(flow)
            h1, h2 = self._level(1), self._level(2)
            rows.append(
                (
                    self.rig.t_s,
                    math.nan if h1 is None else h1,
                    math.nan if h2 is None else h2,
                    self.rig.fb.get("FlowAct", math.nan),
                )
            )
            if until is not None and until():
                break
        return rows

    # -- a, b, c -----------------------------------------------------------------------------------------------
    def bus_and_nodes(self) -> None:
        o = self.o
        info = bus_info(o.iface)
        self.report["bus"] = asdict(info) | {"summary": info.summary()}
        o.say(f"bus: {info.summary()}")
        if not info.healthy():
            raise CommissionError(f"{o.iface} is {info.state}: fix the wiring, termination or bit rate first")
        if o.lockstep and not info.virtual:
            raise CommissionError(f"--time lockstep on {o.iface}, which is not virtual: use realtime on a real bus")
        self.rig = Rig(o.iface, o.lockstep, o.lcm_url, o.reference == "emulator")
        self.rig.listen(0.3)
        if self.rig.last_foreign_sync is not None or self.rig.foreign_cmd_s is not None:
            raise CommissionError(
                "another node sends SYNC or PUMP_CMD (a controller is running): stop it, commissioning drives the pump"
            )
        if o.profile == "native":
            # Our NODE_INFO is the request for every node's (a node that booted before us answers it).
            major, minor = _dbc.protocol_version()
            self.rig.send(
                "NODE_INFO_CONTROLLER",
                {"Node": 1, "ProtocolMajor": major, "ProtocolMinor": minor, "LayoutHash": _dbc.layout_hash32()},
            )
        # Nodes boot and announce themselves (boot-up and state-change heartbeats at once), then a few cycles of
        # the slowest node's heartbeat (the DBC's GenMsgCycleTime) for its cyclic period.
        ours = [n for n in self.rig.nodes.values() if n.name not in ("CONTROLLER", "HMI")]
        if o.profile == "native":
            for _ in range(round(heartbeat_listen_s([n.cycle_s for n in ours]) / PERIOD_S)):
                self.rig.period(None)
        else:
            # No SYNC: a CiA 401 module or a vendor's drive answers it with frames of its own, and the identity
            # object needs none. What our remaining nodes (the switch, an HMI) say meanwhile is reported.
            self.rig.listen(heartbeat_listen_s([n.cycle_s for n in ours]))
        nodes = []
        for node in sorted(ours, key=lambda x: x.node):
            period = cyclic_heartbeat_period(node.beats)
            nodes.append(
                {
                    "node": node.node,
                    "name": node.name,
                    "present": bool(node.beats),
                    "nmt_state": node.nmt_state,
                    "fault": node.fault,
                    "heartbeats": len(node.beats),
                    "heartbeat_period_s": period,
                    "heartbeat_cycle_dbc_s": node.cycle_s or None,
                    "emcy": node.emcy,
                    "node_info": None
                    if node.info is None
                    else {"major": node.info[0], "minor": node.info[1], "layout_hash": f"{node.info[2]:08x}"},
                    "identity": node_info_verdict(node.info)[0]
                    if o.profile == "native"
                    else "not ours (rig.profile): see the handshake",
                }
            )
            if not node.beats:
                o.say(f"node {node.node} {node.name}: not heard")
            else:
                every = f", heartbeat every {period:.3f} s" if period else ""
                dbc = f" (DBC {node.cycle_s:.3f} s)" if period and node.cycle_s else ""
                o.say(f"node {node.node} {node.name}: {node.nmt_state}{every}{dbc}{', FAULT' if node.fault else ''}")
        self.report["nodes"] = nodes
        required = ("PUMP", "LEVEL1", "LEVEL2") if o.profile == "native" else ()
        missing = [str(n["name"]) for n in nodes if not n["present"] and n["name"] in required]
        if missing:
            raise CommissionError(f"no heartbeat from {', '.join(missing)}: power, wiring, node numbers?")
        self._handshake()

    def _identity(self) -> None:
        """rig.profile = cia401: the module's CiA 301 identity object 0x1018, sub 1..4, by SDO upload."""
        assert self.rig is not None
        names = ("vendor_id", "product_code", "revision", "serial")
        ident: dict[str, str] = {}
        for sub, key in enumerate(names, start=1):
            ident[key] = f"0x{self.rig.sdo_upload(self.o.node_id, 0x1018, sub):08X}"
        self.report["handshake"] = {"profile": "cia401", "node_id": self.o.node_id, "identity": ident, "ok": True}
        self.o.say(
            f"handshake: CiA 401 node {self.o.node_id} identity 0x1018: vendor {ident['vendor_id']}, product "
            f"{ident['product_code']}, revision {ident['revision']}, serial {ident['serial']}"
        )

    def _handshake(self) -> None:
        assert self.rig is not None
        if self.o.profile == "cia401":
            self._identity()
            return
        if self.o.profile == "vendor":
            self.report["handshake"] = {"profile": "vendor", "ok": True, "note": "no handshake on a vendor DBC"}
            self.o.say("handshake: no handshake on a vendor DBC (its frames carry no version)")
            return
        foreign = []
        for node in sorted(self.rig.nodes.values(), key=lambda n: n.node):
            if node.name == "CONTROLLER" or (node.info is None and not node.beats):
                continue
            text, ok = node_info_verdict(node.info)
            self.o.say(f"handshake: {node.name}: {text}")
            if not ok:
                foreign.append(f"{node.name} ({text})")
        streams = []
        bad = []
        for fid, st in sorted(self.rig.streams.items()):
            errs = st.dlc_errors + st.crc_errors + st.counter_errors + st.range_errors
            streams.append(asdict(st) | {"id": f"0x{fid:03x}"})
            if errs:
                bad.append(
                    f"{st.name} (DLC {st.dlc_errors}, CRC {st.crc_errors}, counter {st.counter_errors}, "
                    f"range {st.range_errors})"
                )
        db = self.rig.db
        self.report["handshake"] = {
            "profile": "native",
            "dbc_version": db.version,
            "dbc_layout_hash": dbc_layout_hash(),
            "announced_by_nodes": {
                n.name: None if n.info is None else f"{n.info[0]}.{n.info[1]} {n.info[2]:08x}"
                for n in self.rig.nodes.values()
                if n.name != "CONTROLLER" and (n.beats or n.info is not None)
            },
            "foreign_nodes": foreign,
            "streams": streams,
            "ok": not bad and not foreign,
        }
        if foreign:
            raise CommissionError("protocol handshake failed: " + "; ".join(foreign))
        if bad:
            raise CommissionError(
                "frames that do not match protocol/tank_rig.dbc: " + "; ".join(bad) + " (wrong DBC version or E2E?)"
            )
        self.o.say(
            f"handshake: {len(streams)} streams match tank_rig.dbc VERSION {db.version} (layout {dbc_layout_hash()}) "
            "in DLC, E2E CRC, counter and ranges"
        )

    # -- d ----------------------------------------------------------------------------------------------------
    def _settle(self, flow: float) -> float:
        """Runs at flow until both readings move less than steady_rate (cm/s) over 2 s; returns the time taken."""
        assert self.rig is not None
        o = self.o
        t_start = self.rig.t_s
        window = round(2.0 / PERIOD_S)
        r1: list[float] = []
        r2: list[float] = []
        while self.rig.t_s - t_start < o.settle_max_s:
            self.rig.period(flow)
            for tank, buf in ((1, r1), (2, r2)):
                lv = self.rig.level.get(tank)
                buf.append(lv[0] if lv is not None and lv[1] else math.nan)
            if len(r1) >= window and self.rig.n % 50 == 0:
                t = np.arange(window) * PERIOD_S
                slopes = []
                for buf in (r1, r2):
                    y = np.array(buf[-window:])
                    if np.isnan(y).any():
                        slopes.append(math.inf)
                    else:
                        slopes.append(abs(float(np.polyfit(t, y, 1)[0])))
                if max(slopes) < o.steady_rate:
                    return self.rig.t_s - t_start
            r1, r2 = r1[-window:], r2[-window:]
        raise CommissionError(
            f"the levels did not settle within {o.settle_max_s:g} s at {flow:g} cm^3/s (--settle-max, --steady-rate)"
        )

    def _reference(self, point: int, flow: float, t_from: float, t_to: float) -> tuple[float, float]:
        o = self.o
        assert self.rig is not None
        if o.reference == "emulator":
            rows = [(h1, h2) for (t, h1, h2) in self.rig.truth if t_from - 1e-9 <= t <= t_to + 1e-9]
            if not rows:
                raise CommissionError(
                    "--reference emulator: no TANK_PLANT_TRUTH in the sampling window (same --lcm-url as tank-plant?)"
                )
            a = np.array(rows)
            return float(a[:, 0].mean()), float(a[:, 1].mean())
        out = []
        for tank in (1, 2):
            prompt = (
                f"calibration point {point} (pump at {flow:g} cm^3/s, levels steady): read the level of tank {tank} "
                "on its scale (cm from the bottom) and enter it: "
            )
            if o.reference == "ask":
                out.append(_ask_number(prompt))
            else:
                if not self.answers:
                    raise CommissionError(f"{o.reference}: fewer answers than calibration readings (4 needed)")
                out.append(self.answers.pop(0))
                o.say(prompt + f"{out[-1]:g} (from {o.reference})")
        return out[0], out[1]

    def calibrate(self) -> None:
        assert self.rig is not None
        o = self.o
        o.say(
            "calibration: the pump fills both tanks at two flows; at each, wait until the levels are steady and "
            "read both scales"
        )
        points: list[dict[str, float]] = []
        for i, flow in enumerate(o.cal_flows, start=1):
            took = self._settle(flow)
            t_from = self.rig.t_s
            rows = self._run(flow, o.sample_s)
            t_to = self.rig.t_s
            raw = {1: [], 2: []}  # type: dict[int, list[float]]
            # _run calibrates with self.cal, which is still empty here: the rows are raw readings.
            for r in rows:
                raw[1].append(r[1])
                raw[2].append(r[2])
            if any(np.isnan(raw[k]).any() for k in (1, 2)):
                raise CommissionError(f"calibration point {i}: a sensor flagged its reading (range, fault)")
            ref = self._reference(i, flow, t_from - PERIOD_S, t_to)
            points.append(
                {
                    "flow_cm3s": flow,
                    "settle_s": took,
                    "reading1_cm": float(np.mean(raw[1])),
                    "reading2_cm": float(np.mean(raw[2])),
                    "level1_cm": ref[0],
                    "level2_cm": ref[1],
                }
            )
        result = {}
        for tank in (1, 2):
            try:
                off, gain = two_point(
                    (points[0][f"reading{tank}_cm"], points[1][f"reading{tank}_cm"]),
                    (points[0][f"level{tank}_cm"], points[1][f"level{tank}_cm"]),
                )
            except ValueError as exc:
                raise CommissionError(f"level sensor {tank}: {exc}") from None
            self.cal[tank] = (off, gain)
            result[f"level{tank}"] = {"offset_cm": off, "gain": gain}
            o.say(f"level sensor {tank}: reading = {gain:.5f} * level {off:+.4f} cm")
        self.report["calibration"] = {"points": points, **result}

    # -- e ----------------------------------------------------------------------------------------------------
    def _drain_to(self, h1_max: float) -> None:
        assert self.rig is not None
        self._run(0.0, 120.0, until=lambda: (self._level(1) or 0.0) < h1_max)

    def _fill_to(self, h1_min: float, flow: float) -> None:
        self._run(flow, 120.0, until=lambda: (self._level(1) or 0.0) >= h1_min)

    def _step(self, cmd: float, seconds: float) -> tuple[StepFit, list[tuple[float, ...]]]:
        o = self.o
        rows = self._run(
            cmd,
            seconds,
            until=lambda: (
                not (o.level_min < (self._level(1) or 0.0) < o.level_max and (self._level(2) or 0.0) < o.level_max)
            ),
        )
        a = np.array(rows)
        keep = ~np.isnan(a[:, 1]) & ~np.isnan(a[:, 2])
        a = a[keep]
        if len(a) < 20:
            raise CommissionError(f"pump step {cmd:g} cm^3/s: fewer than 20 usable readings")
        # The command goes out with the SYNC of the first row's period: tau from the period before.
        tau = a[:, 0] - (a[0, 0] - PERIOD_S)
        vol = balance(a[:, 0], a[:, 1], a[:, 2], o.area1, o.area2, o.a1, o.a2)
        return fit_step(tau, vol), rows

    def pump_curve(self) -> None:
        o = self.o
        assert self.rig is not None
        o.say("pump curve: command steps, flow from the volume balance of both tanks")
        steps = []
        refill = 100.0
        for cmd in o.pump_steps:
            # A high flow needs room to rise; a low one needs water to drain (readings above level_min).
            if cmd >= 100.0:
                self._drain_to(8.0)
            elif (self._level(1) or 0.0) < 8.0:
                self._fill_to(10.0, refill)
            fit, rows = self._step(cmd, 8.0)
            fb = np.array([r[3] for r in rows[len(rows) // 2 :]])
            steps.append(
                {
                    "cmd_cm3s": cmd,
                    "flow_cm3s": fit.q_cm3s,
                    "tc_s": fit.tc_s,
                    "window_s": len(rows) * PERIOD_S,
                    "rms_cm3": fit.rms_cm3,
                    "flow_meter_cm3s": float(np.nanmean(fb)) if len(fb) else math.nan,
                }
            )
            o.say(
                f"  command {cmd:6.1f} -> {fit.q_cm3s:7.2f} cm^3/s (Tc {fit.tc_s:.2f} s, "
                f"over {len(rows) * PERIOD_S:.1f} s; "
                f"flow meter {steps[-1]['flow_meter_cm3s']:.2f})"
            )
            if fit.q_cm3s > G_FLOW_DETECT_CM3S and abs(fit.q_cm3s - 100.0) < abs(refill - 100.0):
                refill = cmd
        delivering = [s["cmd_cm3s"] for s in steps if s["flow_cm3s"] > G_FLOW_DETECT_CM3S]
        if not delivering:
            raise CommissionError("no command step delivered any flow: is the pump primed and enabled?")
        hi = min(delivering)
        lo = max([0.0] + [s["cmd_cm3s"] for s in steps if s["flow_cm3s"] <= G_FLOW_DETECT_CM3S and s["cmd_cm3s"] < hi])
        probes = []
        while hi - lo > o.dead_band_resolution:
            mid = 0.5 * (lo + hi)
            # Water to drain while the probe may deliver nothing, room to rise if it delivers.
            if (self._level(1) or 0.0) > 16.0:
                self._drain_to(16.0)
            if (self._level(1) or 0.0) < 10.0:
                self._fill_to(12.0, refill)
            fit, _ = self._step(mid, 4.0)
            probes.append({"cmd_cm3s": mid, "flow_cm3s": fit.q_cm3s})
            if fit.q_cm3s > G_FLOW_DETECT_CM3S:
                hi = mid
            else:
                lo = mid
        dead_band = 0.5 * (lo + hi) if lo > 0.0 else 0.0
        o.say(f"  dead band: {dead_band:.2f} cm^3/s (no flow below; {len(probes)} probes)")
        tcs = [s["tc_s"] for s in steps if s["flow_cm3s"] > 20.0]
        self._drain_to(8.0)
        self.report["pump"] = {
            "steps": steps,
            "dead_band_cm3s": dead_band,
            "dead_band_probes": probes,
            "tc_s": float(np.median(tcs)) if tcs else None,
            "outlets": {"area1": o.area1, "area2": o.area2, "a1": o.a1, "a2": o.a2},
        }

    # -- f ----------------------------------------------------------------------------------------------------
    def watchdog(self, rig_config: Path) -> None:
        o = self.o
        assert self.rig is not None
        exe = o.controller
        if exe is None or not os.access(exe, os.X_OK):
            raise CommissionError(f"tank-controller not found at {exe} (--controller)")
        cmd = [str(exe), "run", "--iface", o.iface, "--config", str(rig_config), "--time"]
        cmd += ["lockstep" if o.lockstep else "realtime", "--duration", "0"]
        cmd += ["--set", "control.mode=manual", "--set", f"manual.q={o.kill_flow:g}"]
        if o.lcm_url:
            cmd += ["--lcm-url", o.lcm_url]
        o.say(f"drive watchdog: tank-controller runs the pump at {o.kill_flow:g} cm^3/s, then it is killed (SIGKILL)")
        log_path = rig_config.parent / "controller.log"
        log = log_path.open("w")
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        rig = self.rig
        try:
            end = time.monotonic() + 120.0
            while time.monotonic() < end:
                rig.listen(0.05, light=True)
                if proc.poll() is not None:
                    log.flush()
                    raise CommissionError(
                        f"tank-controller ended before the test (status {proc.returncode}): "
                        f"{log_path.read_text(errors='replace')[-800:]}"
                    )
                if rig.fb.get("FlowAct", 0.0) > 0.5 * o.kill_flow and rig.fb.get("State", 0.0) == 1.0:
                    break
            else:
                raise CommissionError("the pump did not run under tank-controller (RUN, manual mode) within 120 s")
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
            # Everything the controller's last periods caused, up to its last PUMP_FB. In lockstep the plant
            # stops with its SYNC and the bus falls silent; in realtime the sensors go on, nothing is queued.
            if o.lockstep:
                rig.drain(0.3, 120.0)
            else:
                rig.listen(0.02, light=True)
            pre_flow = rig.fb.get("FlowAct", 0.0)
            rig.sync = rig.last_foreign_sync if rig.last_foreign_sync is not None else rig.sync
            # From here commission sends SYNC only (the drive answers SYNC with PUMP_FB). Time 0 is the last
            # PUMP_CMD: in lockstep the plant stood still since (one period per SYNC from now on), in realtime
            # the drive's clock ran on, so the periods count from that frame's arrival.
            last_cmd = rig.foreign_cmd_wall if rig.foreign_cmd_wall is not None else time.monotonic()
            rig.n = 0 if o.lockstep else math.floor((time.monotonic() - last_cmd) / PERIOD_S)
            rig.t0_wall = last_cmd
            rows = []
            trip_s = None
            for _ in range(round(20.0 / PERIOD_S)):
                rig.period(None)
                flow = rig.fb.get("FlowAct", math.nan)
                wd = bool(rig.fb.get("FaultWatchdog", 0.0))
                rows.append((rig.t_s, flow, wd))
                if wd and trip_s is None:
                    trip_s = rig.t_s
                if trip_s is not None and flow <= 0.01:
                    break
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
            log.close()
        a = np.array([(t, f) for t, f, _ in rows])
        below = [t for t, f in a if f < 0.05 * pre_flow]
        zero = [t for t, f in a if f <= 0.01]
        ok = trip_s is not None and trip_s <= o.drive_timeout_s + 2 * PERIOD_S
        self.report["watchdog"] = {
            "flow_before_cm3s": pre_flow,
            "documented_timeout_s": o.drive_timeout_s,
            "watchdog_reported_after_s": trip_s,
            "flow_below_5pct_after_s": below[0] if below else None,
            "flow_zero_after_s": zero[0] if zero else None,
            "resolution_s": PERIOD_S,
            "ok": ok,
        }
        o.say(
            f"  PUMP_FB FaultWatchdog after {trip_s} s (documented {o.drive_timeout_s:g} s); flow below 5 % after "
            f"{below[0] if below else None} s, 0 after {zero[0] if zero else None} s: " + ("PASS" if ok else "FAIL")
        )


def _load_answers(path: Path) -> list[float]:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CommissionError(f"--reference {path}: {exc}") from None
    values = data.get("levels") if isinstance(data, dict) else data
    if not isinstance(values, list) or not all(isinstance(v, int | float) for v in values) or len(values) != 4:
        raise CommissionError(
            f'--reference {path}: expected {{"levels": [t1_point1, t2_point1, t1_point2, t2_point2]}} (4 numbers, cm)'
        )
    return [float(v) for v in values]


def _ask_number(prompt: str) -> float:
    while True:
        try:
            text = input(prompt)
        except EOFError:
            raise CommissionError("no answer on standard input (use --reference FILE for a scripted run)") from None
        try:
            v = float(text)
        except ValueError:
            print(f"'{text}' is not a number; enter the level in cm, e.g. 12.5", file=sys.stderr)
            continue
        if math.isfinite(v) and 0.0 <= v <= 50.0:
            return v
        print("the level must be 0 .. 50 cm", file=sys.stderr)


# --------------------------------------------------------------------------------------------------------------
# Output


def measured_curve(pump: dict[str, Any]) -> list[tuple[float, float]]:
    """The pump curve of the report as config points: (0, 0), then the measured steps (command, delivered
    flow), monotonic, at most 8 points, flows within the DBC's 300 cm^3/s. tank-plant's and tank-controller's
    pump.curve_cmd / curve_flow take the same points (with pump.dead_band, below which nothing flows)."""
    # Reduced to 8 points with (0, 0) and the highest step kept: the top of the curve is the drive's authority
    # (cutting it would cap the controller's command below what the drive can deliver).
    steps = [(s["cmd_cm3s"], max(s["flow_cm3s"], 0.0)) for s in pump["steps"] if s["cmd_cm3s"] > 0.0]
    return [(c, min(q, 300.0)) for c, q in monotonic_curve([(0.0, 0.0), *steps])]


def rig_config_text(report: dict[str, Any]) -> str:
    """The tank-controller INI: the sensor calibration (the controller's [level1]/[level2] keys) and the drive
    as measured: [pump] lag, dead_band, curve_cmd, curve_flow (the controller commands through the inverse
    curve and expects the curve's flow back)."""
    lines = [
        f"; tank-controller rig configuration written by `hil commission` ({report['when']}, {report['iface']}).",
        "; Load it with tank-controller --config FILE (or copy its sections into your own file: each section may",
        "; appear only once per file). docs/real-rig.md",
    ]
    cal = report.get("calibration", {})
    for tank in (1, 2):
        c = cal.get(f"level{tank}")
        if c:
            lines += ["", f"[level{tank}]", f"offset = {c['offset_cm']:.4f}", f"gain = {c['gain']:.5f}"]
    pump = report.get("pump")
    if pump:
        lines += ["", "; Pump curve measured (command -> delivered cm^3/s):"]
        lines += [f";   {s['cmd_cm3s']:g} -> {s['flow_cm3s']:.2f}" for s in pump["steps"]]
        keys = [f"lag = {pump['tc_s']:.3f}"] if pump.get("tc_s") else []
        pts = measured_curve(pump)
        if pts[-1][1] > pts[0][1] and pump["dead_band_cm3s"] < pts[-1][0]:
            keys += [
                f"dead_band = {pump['dead_band_cm3s']:.2f}",
                "curve_cmd = " + ", ".join(f"{c:g}" for c, _ in pts),
                "curve_flow = " + ", ".join(f"{q:.2f}" for _, q in pts),
            ]
        else:
            lines += [
                f"; dead band {pump['dead_band_cm3s']:.2f} cm^3/s; not written as pump.curve_*: the drive "
                "delivered no rising flow (a curve the controller cannot invert)"
            ]
        if keys:
            lines += ["", "[pump]", *keys]
    return "\n".join(lines) + "\n"


def plant_config_text(report: dict[str, Any]) -> str:
    """The tank-plant INI that makes the emulator behave like the measured rig (pump curve, dead band, sensors)."""
    lines = [f"; tank-plant configuration matching the rig commissioned on {report['when']} (hil commission)."]
    pump = report.get("pump")
    if pump:
        pts = measured_curve(pump)
        lines += [
            "[pump]",
            f"dead_band = {pump['dead_band_cm3s']:.2f}",
            "curve_cmd = " + ", ".join(f"{c:g}" for c, _ in pts),
            "curve_flow = " + ", ".join(f"{q:.2f}" for _, q in pts),
        ]
    cal = report.get("calibration", {})
    for tank in (1, 2):
        c = cal.get(f"level{tank}")
        if c:
            lines += [f"[level{tank}]", f"offset = {c['offset_cm']:.4f}", f"gain = {c['gain']:.5f}"]
    return "\n".join(lines) + "\n"


def report_markdown(report: dict[str, Any]) -> str:
    out = [f"# Commissioning report: {report['iface']} ({report['when']})", ""]
    bus = report.get("bus")
    if bus:
        out += ["## Bus", "", bus["summary"], ""]
    if report.get("nodes"):
        out += [
            "## Nodes",
            "",
            "| node | name | present | NMT | fault | heartbeat period | identity |",
            "|---|---|---|---|---|---|---|",
        ]
        for n in report["nodes"]:
            hb = f"{n['heartbeat_period_s']:.3f} s" if n["heartbeat_period_s"] else "-"
            if n.get("heartbeat_cycle_dbc_s"):
                hb += f" (DBC {n['heartbeat_cycle_dbc_s']:.3f} s)"
            out.append(
                f"| {n['node']} | {n['name']} | {'yes' if n['present'] else 'NO'} | {n['nmt_state']} | "
                f"{'yes' if n['fault'] else 'no'} | {hb} | {n.get('identity', '-')} |"
            )
        out.append("")
    hs = report.get("handshake")
    if hs and hs.get("profile") == "cia401":
        ident = hs["identity"]
        out += [
            "## Identity (CiA 301 0x1018)",
            "",
            f"CiA 401 node {hs['node_id']}: vendor id {ident['vendor_id']}, product code {ident['product_code']}, "
            f"revision {ident['revision']}, serial number {ident['serial']}.",
            "",
        ]
    elif hs and hs.get("profile") == "vendor":
        out += ["## Protocol handshake", "", "No handshake on a vendor DBC: its frames carry no version.", ""]
    elif hs:
        announced = hs.get("announced_by_nodes") or {}
        out += [
            "## Protocol handshake",
            "",
            f"DBC VERSION {hs['dbc_version']}, layout hash {hs['dbc_layout_hash']}. NODE_INFO: "
            + (", ".join(f"{k} {v or 'none'}" for k, v in announced.items()) or "none")
            + (f"; **built from another DBC: {'; '.join(hs['foreign_nodes'])}**" if hs.get("foreign_nodes") else "")
            + f". Every stream checked against the DBC: {'OK' if hs['ok'] else 'MISMATCH'}.",
            "",
            "| ID | frame | frames | DLC errors | CRC errors | counter errors | range errors |",
            "|---|---|---|---|---|---|---|",
        ]
        out += [
            f"| {s['id']} | {s['name']} | {s['frames']} | {s['dlc_errors']} | {s['crc_errors']} | "
            f"{s['counter_errors']} | {s['range_errors']} |"
            for s in hs["streams"]
        ]
        out.append("")
    cal = report.get("calibration")
    if cal:
        out += [
            "## Level sensors",
            "",
            "| point | pump cm^3/s | reading 1 | level 1 | reading 2 | level 2 |",
            "|---|---|---|---|---|---|",
        ]
        out += [
            f"| {i} | {p['flow_cm3s']:g} | {p['reading1_cm']:.4f} | {p['level1_cm']:.4f} | {p['reading2_cm']:.4f} | "
            f"{p['level2_cm']:.4f} |"
            for i, p in enumerate(cal["points"], start=1)
        ]
        out += [
            "",
            *(
                f"- sensor {t}: reading = {cal[f'level{t}']['gain']:.5f} * level "
                f"{cal[f'level{t}']['offset_cm']:+.4f} cm"
                for t in (1, 2)
            ),
            "",
        ]
    pump = report.get("pump")
    if pump:
        out += [
            "## Pump curve",
            "",
            "| command cm^3/s | delivered cm^3/s | flow meter | Tc s | window s |",
            "|---|---|---|---|---|",
        ]
        out += [
            f"| {s['cmd_cm3s']:g} | {s['flow_cm3s']:.2f} | {s['flow_meter_cm3s']:.2f} | {s['tc_s']:.2f} | "
            f"{s['window_s']:.1f} |"
            for s in pump["steps"]
        ]
        out += ["", f"Dead band: {pump['dead_band_cm3s']:.2f} cm^3/s (no flow below).", ""]
    wd = report.get("watchdog")
    if wd:
        out += [
            "## Drive watchdog",
            "",
            f"tank-controller killed (SIGKILL) at {wd['flow_before_cm3s']:.1f} cm^3/s: PUMP_FB FaultWatchdog after "
            f"{wd['watchdog_reported_after_s']} s (documented {wd['documented_timeout_s']:g} s, resolution "
            f"{wd['resolution_s']:g} s), flow below 5 % after {wd['flow_below_5pct_after_s']} s, 0 after "
            f"{wd['flow_zero_after_s']} s: {'PASS' if wd['ok'] else 'FAIL'}.",
            "",
        ]
    return "\n".join(out)


# --------------------------------------------------------------------------------------------------------------
# Command line


def _flows(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': comma-separated numbers, cm^3/s") from None
    if not values or not all(0.0 < v <= 300.0 for v in values):
        raise argparse.ArgumentTypeError(f"'{text}': each flow must be in (0, 300] cm^3/s")
    return values


def _pos(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0 (got {text})")
    return v


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "commission",
        help="commission a rig: bus, nodes, protocol, sensor calibration, pump curve, drive watchdog",
        description="Checks the bus and the nodes on IFACE, calibrates both level sensors (guided), measures the "
        "pump curve and its dead band and proves that the drive stops when the controller dies; writes a report "
        "(commission.md, commission.json), a tank-controller config (rig.ini: tank-controller --config rig.ini) "
        "and a tank-plant config matching the rig (rig-plant.ini). No controller may run meanwhile "
        "(docs/real-rig.md).",
    )
    p.add_argument("--iface", required=True, help="CAN interface, e.g. can0 (or vcan0 with the emulator)")
    p.add_argument(
        "--time",
        choices=("realtime", "lockstep"),
        default="realtime",
        help="realtime (a real rig; default) or lockstep (vcan only, tank-plant --time lockstep)",
    )
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/commission-<time>/)")
    p.add_argument(
        "--reference",
        default="ask",
        help="where the true levels of the calibration come from: ask (prompt; default), emulator "
        '(TANK_PLANT_TRUTH over LCM) or a JSON file {"levels": [t1, t2, t1, t2]} (cm, point 1 then 2)',
    )
    p.add_argument("--lcm-url", default=None, help="LCM URL of the emulator's truth and of the controller (f)")
    p.add_argument("--area1", type=_pos, default=32.0, help="cross section of tank 1, cm^2 (default 32)")
    p.add_argument("--area2", type=_pos, default=32.0, help="cross section of tank 2, cm^2 (default 32)")
    p.add_argument("--a1", type=_pos, default=14.3, help="outlet coefficient of tank 1, cm^(5/2)/s (default 14.3)")
    p.add_argument("--a2", type=_pos, default=14.3, help="outlet coefficient of tank 2, cm^(5/2)/s (default 14.3)")
    p.add_argument(
        "--cal-flows",
        type=_flows,
        default=(60.0, 110.0),
        help="the two pump flows of the calibration points, cm^3/s (default 60,110: about 4 and 18 cm in tank 1)",
    )
    p.add_argument("--steady-rate", type=_pos, default=0.01, help="levels steady below this, cm/s (default 0.01)")
    p.add_argument("--settle-max", type=_pos, default=300.0, help="longest wait for steady levels, s (default 300)")
    p.add_argument(
        "--pump-steps",
        type=_flows,
        default=(30.0, 60.0, 90.0, 120.0, 160.0, 200.0, 250.0, 300.0),
        help="commanded flows of the pump-curve steps, cm^3/s",
    )
    p.add_argument("--drive-timeout", type=_pos, default=0.5, help="the drive's documented command timeout, s")
    p.add_argument("--kill-flow", type=_pos, default=100.0, help="manual flow of the watchdog test, cm^3/s")
    p.add_argument("--controller", type=Path, default=None, help="tank-controller (default: build/bin/tank-controller)")
    p.add_argument("--skip-watchdog", action="store_true", help="leave out the watchdog test (f)")
    p.add_argument(
        "--profile",
        choices=("native", "cia401", "vendor"),
        default="native",
        help="rig.profile of the rig: native (our nodes; default), cia401 (read the module's identity object "
        "0x1018 by SDO) or vendor (no handshake); cia401 and vendor stop after the handshake (c)",
    )
    p.add_argument(
        "--node-id",
        type=int,
        choices=range(1, 128),
        metavar="1..127",
        default=32,
        help="--profile cia401: the module's CANopen node id (cia401.node_id, default 32)",
    )


def main(args: argparse.Namespace) -> int:
    if len(args.cal_flows) != 2:
        print("hil commission: --cal-flows needs two flows", file=sys.stderr)
        return 2
    out: Path = args.out or _dbc.REPO / "results" / f"commission-{_dt.datetime.now():%Y%m%d-%H%M%S}"
    out.mkdir(parents=True, exist_ok=True)
    opts = Options(
        iface=args.iface,
        lockstep=args.time == "lockstep",
        reference=args.reference,
        lcm_url=args.lcm_url,
        area1=args.area1,
        area2=args.area2,
        a1=args.a1,
        a2=args.a2,
        cal_flows=(args.cal_flows[0], args.cal_flows[1]),
        steady_rate=args.steady_rate,
        settle_max_s=args.settle_max,
        pump_steps=args.pump_steps,
        drive_timeout_s=args.drive_timeout,
        kill_flow=args.kill_flow,
        controller=args.controller or _dbc.REPO / "build" / "bin" / "tank-controller",
        skip_watchdog=args.skip_watchdog,
        profile=args.profile,
        node_id=args.node_id,
    )
    com = Commissioning(opts)
    status = 0
    wall: dict[str, float] = {}
    com.report["wall_s"] = wall

    def timed(name: str, step: Callable[[], None]) -> None:
        t0 = time.monotonic()
        step()
        wall[name] = round(time.monotonic() - t0, 1)

    try:
        timed("bus_nodes_handshake", com.bus_and_nodes)
        if opts.profile != "native":
            raise StopAfterHandshake(
                f"--profile {opts.profile}: the calibration, the pump curve and the watchdog test (d..f) drive our "
                "own PUMP_CMD and LEVEL frames and are not done on this profile; the report has steps a..c"
            )
        timed("calibration", com.calibrate)
        timed("pump_curve", com.pump_curve)
        (out / "rig.ini").write_text(rig_config_text(com.report))
        if not opts.skip_watchdog:
            timed("watchdog", lambda: com.watchdog(out / "rig.ini"))
            status = 0 if com.report["watchdog"]["ok"] else 1
    except StopAfterHandshake as exc:
        print(f"hil commission: {exc}")
        com.report["stopped"] = str(exc)
    except CommissionError as exc:
        print(f"hil commission: {exc}", file=sys.stderr)
        com.report["error"] = str(exc)
        status = 1
    finally:
        if com.rig is not None:
            com.rig.close()
    (out / "commission.json").write_text(json.dumps(com.report, indent=1, default=str) + "\n")
    (out / "commission.md").write_text(report_markdown(com.report))
    if "calibration" in com.report:
        (out / "rig.ini").write_text(rig_config_text(com.report))
        (out / "rig-plant.ini").write_text(plant_config_text(com.report))
    print(f"hil commission: report {out / 'commission.md'}, controller config {out / 'rig.ini'}")
    return status
