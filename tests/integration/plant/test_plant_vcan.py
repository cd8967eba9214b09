"""tank-plant on a real SocketCAN bus (CTest label "vcan"; run inside scripts/vcan-sandbox).

A python-can script plays the controller: it sends SYNC (and PUMP_CMD with E2E) and decodes what the plant
answers with cantools against protocol/tank_rig.dbc (tests/support/fake_rig.py). Environment: TANK_PLANT_BIN
(the executable), TANK_BUILD_DIR (for the generated LCM Python types), TANK_DBC (the DBC file).
"""

from __future__ import annotations

import math
import os
import select
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import lcm
import pytest
from fake_rig import CH_TRUTH, DB, ID, IFACE, Sender, decode

BIN = os.environ.get("TANK_PLANT_BIN", "build/bin/tank-plant")
BUILD = Path(os.environ.get("TANK_BUILD_DIR", "build"))
sys.path.insert(0, str(BUILD / "lcmtypes" / "python"))
from tankhil import plant_truth_t  # noqa: E402  (generated at build time)

# A port of its own so that other LCM users (and other tests) cannot cross-talk.
LCM_URL = "udpm://239.255.76.67:7741?ttl=0"


class Controller:
    """The controller's side of the lockstep handshake."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.sender = Sender(bus)

    def pump_cmd(self, flow: float, enable: bool = True) -> None:
        self.sender.send("PUMP_CMD", {"Enable": int(enable), "Mode": 0, "FlowCmd": flow})

    def sync(self, n: int, timeout_s: float = 2.0) -> list[can.Message]:
        """Sends SYNC(n) and returns every frame up to and including PUMP_FB with SyncEcho = n."""
        self.bus.send(can.Message(arbitration_id=ID["SYNC"], data=bytes([n & 0xFF]), is_extended_id=False))
        frames: list[can.Message] = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.bus.recv(timeout=deadline - time.monotonic())
            if msg is None:
                break
            frames.append(msg)
            if msg.arbitration_id == ID["PUMP_FB"] and decode(msg.arbitration_id, msg.data)["SyncEcho"] == n & 0xFF:
                return frames
        raise AssertionError(f"no PUMP_FB with SyncEcho {n & 0xFF} within {timeout_s} s; got {frames}")


def start_plant(bus: can.BusABC, *args: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [BIN, "--iface", IFACE, "--lcm-url", LCM_URL, "--time", "lockstep", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.5)
        if msg is not None and msg.arbitration_id == ID["HEARTBEAT_PUMP"]:
            assert decode(msg.arbitration_id, msg.data)["State"] == 0  # boot-up
            # The instant-0 sensor frames follow the heartbeats.
            while bus.recv(timeout=0.2) is not None:
                pass
            return proc
        if proc.poll() is not None:
            raise AssertionError(f"tank-plant exited with {proc.returncode}: {proc.stderr.read()}")
    proc.kill()
    raise AssertionError("tank-plant sent no boot-up heartbeat within 10 s")


def stop_plant(proc: subprocess.Popen[str]) -> None:
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err


@pytest.fixture()
def bus() -> Iterator[can.BusABC]:
    b = can.Bus(interface="socketcan", channel=IFACE)
    yield b
    b.shutdown()


def test_lockstep_answers_sync_in_order(bus: can.BusABC) -> None:
    proc = start_plant(bus, "--h1", "13.6", "--h2", "9")
    ctl = Controller(bus)
    try:
        for n in range(40):
            frames = ctl.sync(n)
            ids = [f.arbitration_id for f in frames]
            names = [DB.get_message_by_frame_id(i).name for i in ids]
            # Heartbeats (every 500 ms of plant time and at once on an NMT state change: the boot-up in the first
            # period, OPERATIONAL when nodes.preop ends at 100 ms) come first, then LEVEL1, LEVEL2, LEVEL_SWITCH
            # (every 100 ms and on a change) and PUMP_FB last.
            t_ms = (n + 1) * 10
            switch = ["LEVEL_SWITCH"] if t_ms % 100 == 0 else []
            process = [x for x in names if not x.startswith("HEARTBEAT")]
            assert process == ["LEVEL1", "LEVEL2", *switch, "PUMP_FB"], names
            if t_ms in (10, 100):
                assert names[:4] == ["HEARTBEAT_PUMP", "HEARTBEAT_LEVEL1", "HEARTBEAT_LEVEL2", "HEARTBEAT_SWITCH"]
                # PRE_OPERATIONAL at boot, then OPERATIONAL
                assert decode(ids[0], frames[0].data)["State"] == (5 if t_ms == 100 else 127)
            else:
                assert len(names) == 3 + len(switch), names
            level1 = decode(ID["LEVEL1"], frames[-3 - len(switch)].data)
            assert 12.0 < level1["Level"] < 14.2  # draining: nothing is commanded
            assert level1["NotReady"] == (1 if (n + 1) * 10 < 100 else 0)
            fb = decode(ID["PUMP_FB"], frames[-1].data)
            assert fb["SyncEcho"] == n
    finally:
        stop_plant(proc)


def test_pump_watchdog_stops_the_pump(bus: can.BusABC) -> None:
    proc = start_plant(bus)
    ctl = Controller(bus)
    try:
        fbs = []
        emcy = []
        for n in range(140):
            if n < 60:
                ctl.pump_cmd(100.0)
            frames = ctl.sync(n)
            fbs.append(decode(ID["PUMP_FB"], frames[-1].data))
            emcy += [decode(f.arbitration_id, f.data) for f in frames if f.arbitration_id == ID["EMCY_PUMP"]]
        # The commands from period 5 on are followed (the drive is pre-operational for 50 ms).
        assert fbs[59]["FlowAct"] > 30.0
        assert fbs[59]["State"] == 1 and fbs[59]["FaultWatchdog"] == 0
        # The last command came at plant time 0.59 s; the 0.5 s watchdog trips at 1.09 s, i.e. after SYNC 108.
        tripped = [n for n, fb in enumerate(fbs) if fb["FaultWatchdog"] == 1]
        assert tripped[0] == 108
        assert all(fbs[n]["State"] == 2 for n in tripped)
        # The drive keeps following the last command until the trip, then its flow decays with Tc = 1 s.
        assert fbs[108]["FlowAct"] > fbs[59]["FlowAct"]
        assert fbs[139]["FlowAct"] == pytest.approx(fbs[108]["FlowAct"] * math.exp(-0.31), abs=0.5)
        assert [e["ErrorCode"] for e in emcy] == [0x8250]
    finally:
        stop_plant(proc)


def run_scripted(bus: can.BusABC, periods: int) -> tuple[list[bytes], list[tuple[int, bytes]]]:
    """One lockstep run with commands, noise and an events file; returns the truth messages and the frames."""
    lc = lcm.LCM(LCM_URL)
    truth: list[bytes] = []
    lc.subscribe(CH_TRUTH, lambda _c, data: truth.append(data))
    events = BUILD / "plant_vcan_events.txt"
    events.write_text("0.3 disturbance.qd2 -20\n0.6 level2.fault drift\n0.6 level2.fault_magnitude 0.5\n")
    proc = start_plant(
        bus,
        "--h1",
        "13.6",
        "--h2",
        "9",
        "--seed",
        "11",
        "--events",
        str(events),
        "--set",
        "level1.noise_std=0.05",
        "--set",
        "level2.rate=50",
    )
    ctl = Controller(bus)
    frames: list[tuple[int, bytes]] = []
    try:
        for n in range(periods):
            ctl.pump_cmd(95.64 if n < 40 else 130.0)
            frames += [(f.arbitration_id, bytes(f.data)) for f in ctl.sync(n)]
            while select.select([lc.fileno()], [], [], 0)[0]:
                lc.handle()
        deadline = time.monotonic() + 5.0
        while len(truth) < periods + 1 and time.monotonic() < deadline:
            if select.select([lc.fileno()], [], [], 0.1)[0]:
                lc.handle()
    finally:
        stop_plant(proc)
    return truth, frames


def test_two_lockstep_runs_are_bit_identical(bus: can.BusABC) -> None:
    periods = 100
    truth_a, frames_a = run_scripted(bus, periods)
    truth_b, frames_b = run_scripted(bus, periods)
    decoded_a = [plant_truth_t.decode(d) for d in truth_a]
    decoded_b = [plant_truth_t.decode(d) for d in truth_b]
    by_sample_a = {t.sample: raw for t, raw in zip(decoded_a, truth_a, strict=True)}
    by_sample_b = {t.sample: raw for t, raw in zip(decoded_b, truth_b, strict=True)}
    common = sorted(set(by_sample_a) & set(by_sample_b))
    # LCM is UDP: tolerate a lost datagram, but every sample both runs delivered must be identical.
    assert periods in common and len(common) >= 0.9 * periods
    for s in common:
        assert by_sample_a[s] == by_sample_b[s], f"truth of sample {s} differs"
    assert frames_a == frames_b
    last = plant_truth_t.decode(by_sample_a[periods])
    assert last.utime == periods * 10000
    assert last.qd2_cm3s == -20.0 and last.sensor2_fault == 4
    assert last.q_cmd_cm3s == 130.0 and last.cvode_steps > 0


def test_bad_config_exits_2_and_names_the_key() -> None:
    r = subprocess.run([BIN, "--iface", IFACE, "--set", "level1.rate=500"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2
    assert "[level1] rate = '500': faster than the plant sample rate; allowed: 0.01 .. 100 Hz" in r.stderr
    r = subprocess.run([BIN, "--iface", IFACE, "--set", "pump.watchdog=0"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2
    assert "[pump] watchdog = '0': out of range; allowed: 0.001 .. 60 s" in r.stderr


def test_missing_interface_is_bad_usage() -> None:
    r = subprocess.run([BIN, "--iface", "vcan9", "--time", "lockstep"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2
    assert "vcan9" in r.stderr


def test_scaled_mode_paces_and_stops_at_duration(bus: can.BusABC) -> None:
    """4x faster than real time: 2 s of plant time take about 0.5 s; SYNC is answered on the fly.

    The sensors run at 10 Hz so that a slow guest's Python keeps up with the frames."""
    lc = lcm.LCM(LCM_URL)
    truth: list[bytes] = []
    lc.subscribe(CH_TRUTH, lambda _c, data: truth.append(data))
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [
            BIN,
            "--iface",
            IFACE,
            "--lcm-url",
            LCM_URL,
            "--time",
            "scaled",
            "--scale",
            "4",
            "--duration",
            "2",
            "--set",
            "level1.rate=10",
            "--set",
            "level2.rate=10",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    echoes = []
    level_frames = 0
    n = 0
    while proc.poll() is None and time.monotonic() - t0 < 10.0:
        bus.send(can.Message(arbitration_id=ID["SYNC"], data=bytes([n & 0xFF]), is_extended_id=False))
        n += 1
        end = time.monotonic() + 0.02
        while time.monotonic() < end:
            msg = bus.recv(timeout=0.005)
            if msg is not None and msg.arbitration_id == ID["PUMP_FB"]:
                echoes.append(decode(msg.arbitration_id, msg.data)["SyncEcho"])
            elif msg is not None and msg.arbitration_id == ID["LEVEL1"]:
                level_frames += 1
        while select.select([lc.fileno()], [], [], 0)[0]:
            lc.handle()
    wall = time.monotonic() - t0
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert 0.4 < wall < 3.0
    while (msg := bus.recv(timeout=0.2)) is not None:
        level_frames += msg.arbitration_id == ID["LEVEL1"]
    while select.select([lc.fileno()], [], [], 0.2)[0]:
        lc.handle()
    # LCM is UDP: a slow guest may drop some; what arrives is in order, on the grid, and ends at 2 s.
    samples = [plant_truth_t.decode(d) for d in truth]
    assert len(samples) > 100
    assert all(t.utime == t.sample * 10000 for t in samples)
    assert [t.sample for t in samples] == sorted(t.sample for t in samples)
    assert samples[-1].sample <= 200
    assert len(echoes) > 3 and echoes == sorted(echoes)
    # 10 Hz over 2 s of plant time: 21 samples (t = 0 may come before our socket reads).
    assert 20 <= level_frames <= 21


def test_sigint_in_realtime_is_a_clean_exit_0(bus: can.BusABC) -> None:
    """SIGINT (like SIGTERM in the other tests) stops a realtime run at once, exit status 0."""
    import signal

    proc = subprocess.Popen(
        [BIN, "--iface", IFACE, "--lcm-url", LCM_URL, "--time", "realtime"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 10.0
    seen = False
    while time.monotonic() < deadline and not seen:
        msg = bus.recv(timeout=0.5)
        seen = msg is not None and msg.arbitration_id == ID["LEVEL1"]
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
    assert seen, "no LEVEL1 frame from a realtime plant within 10 s"
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert time.monotonic() - t0 < 2.0


def test_solver_failure_sends_emcy_and_exits_1(bus: can.BusABC) -> None:
    """A CVODE failure (too little work allowed per period) is published as EMCY_PUMP SOFTWARE/CRITICAL with
    the tank_model status, the truth of the instant reached carries model_status, and the process exits 1
    naming the CVODE flag."""
    lc = lcm.LCM(LCM_URL)
    truth: list[bytes] = []
    lc.subscribe(CH_TRUTH, lambda _c, data: truth.append(data))
    proc = start_plant(bus, "--h1", "13.6", "--h2", "9", "--set", "model.max_steps=1")
    bus.send(can.Message(arbitration_id=ID["SYNC"], data=bytes([0]), is_extended_id=False))
    emcy = None
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and emcy is None:
        msg = bus.recv(timeout=0.5)
        if msg is not None and msg.arbitration_id == ID["EMCY_PUMP"]:
            emcy = decode(msg.arbitration_id, msg.data)
    _, err = proc.communicate(timeout=10)
    assert emcy is not None, err
    assert emcy["ErrorCode"] == 0x6000 and emcy["Severity"] == 3 and emcy["Info"] == 4  # TANK_MODEL_ERR_SOLVER
    assert proc.returncode == 1, err
    assert "plant model failed" in err and "CV_TOO_MUCH_WORK" in err
    while select.select([lc.fileno()], [], [], 0.5)[0]:
        lc.handle()
    statuses = [plant_truth_t.decode(d).model_status for d in truth]
    assert statuses and statuses[-1] == 4 and all(st == 0 for st in statuses[:-1]), statuses
