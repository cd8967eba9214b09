"""tank-controller on a real SocketCAN bus (CTest label "vcan"; run inside scripts/vcan-sandbox).

A python-can thread plays the rig nodes: on every SYNC it answers with LEVEL1, LEVEL2, LEVEL_SWITCH (both
switches healthy) and PUMP_FB (E2E protected, SyncEcho = the SYNC counter, a pump that follows the command
through a 1 s lag) and sends the four heartbeats every 10th SYNC; each part can be switched off (frames:
tests/support/fake_rig.py). A second socket records what the controller sends. Environment:
TANK_CONTROLLER_BIN, TANK_BUS_BIN, TANK_BUILD_DIR (generated LCM Python types), TANK_DBC.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import can
import lcm
import pytest
from e2e_ref import e2e_ok, payload_crc
from fake_rig import CH_CMD, CH_STATUS, DB, ID, IFACE, Sender, decode, value

BIN = os.environ.get("TANK_CONTROLLER_BIN", "build/bin/tank-controller")
TANK_BUS = os.environ.get("TANK_BUS_BIN", "build/bin/tank-bus")
BUILD = Path(os.environ.get("TANK_BUILD_DIR", "build"))
sys.path.insert(0, str(BUILD / "lcmtypes" / "python"))
from tankhil import controller_command_t, controller_status_t  # noqa: E402  (generated at build time)

# A port of its own so that other LCM users (and other tests) cannot cross-talk.
LCM_URL = "udpm://239.255.76.67:7753?ttl=0"
STATE = {name: value("CTRL_STATUS", "State", name) for name in ("INIT", "WAIT_FOR_NODES", "RUN", "SAFE")}
CTRL_FAULT_LEVEL1_TIMEOUT = controller_status_t.FAULT_LEVEL1_TIMEOUT
CTRL_FAULT_SETPOINT_REJECTED = controller_status_t.FAULT_SETPOINT_REJECTED
CTRL_FAULT_REMOTE_REFUSED = controller_status_t.FAULT_REMOTE_REFUSED
EMCY_E2E_FAILURE = value("EMCY_CONTROLLER", "ErrorCode", "E2E_FAILURE")
EMCY_NO_ERROR = value("EMCY_CONTROLLER", "ErrorCode", "NO_ERROR")


class FakeRig(threading.Thread):
    """PUMP, LEVEL1, LEVEL2 and SWITCH answering SYNC; flags switch parts off while running."""

    def __init__(self, heartbeats: bool = True, levels: bool = True, h1_cm: float = 13.6, h2_cm: float = 9.0) -> None:
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="socketcan", channel=IFACE)
        self.sender = Sender(self.bus)
        self.heartbeats = heartbeats
        self.levels = levels
        self.h1_cm = h1_cm
        self.h2_cm = h2_cm
        self.flow_cm3s = 0.0
        self.command_cm3s = 0.0
        self.syncs = 0
        self.last_level_s = 0.0
        self.stop_event = threading.Event()

    def run(self) -> None:
        while not self.stop_event.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            if msg.arbitration_id == ID["PUMP_CMD"] and e2e_ok(msg.arbitration_id, msg.data):
                s = decode(msg.arbitration_id, msg.data)
                self.command_cm3s = s["FlowCmd"] if s["Enable"] and s["Mode"] == 0 else 0.0
            elif msg.arbitration_id == ID["SYNC"]:
                self.answer(msg.data[0])

    def answer(self, n: int) -> None:
        # The drive's actuator, eq. (25) with Tc = 1 s, advanced one 10 ms period (backward Euler).
        self.flow_cm3s += 0.01 / 1.01 * (self.command_cm3s - self.flow_cm3s)
        if self.heartbeats and self.syncs % 10 == 0:
            for node in ("PUMP", "LEVEL1", "LEVEL2", "SWITCH"):
                self.sender.send(f"HEARTBEAT_{node}", {"State": 5, "Fault": 0})
        if self.levels:
            for name, level in (("LEVEL1", self.h1_cm), ("LEVEL2", self.h2_cm)):
                self.sender.send(
                    name, {"UnderRange": 0, "OverRange": 0, "SensorFault": 0, "NotReady": 0, "Level": level}
                )
            self.last_level_s = time.monotonic()
        self.sender.send("LEVEL_SWITCH", {"NotReady": 0, "Tank1": 0, "Tank2": 0})
        self.sender.send(
            "PUMP_FB",
            {
                "State": 1,
                "FlowAct": round(self.flow_cm3s, 2),
                "FaultWatchdog": 0,
                "FaultOverCurrent": 0,
                "FaultOverTemp": 0,
                "FaultDryRun": 0,
                "SyncEcho": n,
            },
        )
        self.syncs += 1

    def stop(self) -> None:
        self.stop_event.set()
        self.join(timeout=2.0)
        self.bus.shutdown()


@dataclass
class Frame:
    t: float
    name: str
    data: bytes
    signals: dict = field(default_factory=dict)


class Recorder(threading.Thread):
    """Every frame the controller sends, with its arrival time."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.bus = can.Bus(
            interface="socketcan",
            channel=IFACE,
            can_filters=[
                {"can_id": ID[n], "can_mask": 0x7FF}
                for n in ("SYNC", "PUMP_CMD", "CTRL_STATUS", "EMCY_CONTROLLER", "HEARTBEAT_CONTROLLER")
            ],
        )
        self.frames: list[Frame] = []
        self.lock = threading.Lock()
        self.stop_event = threading.Event()

    def run(self) -> None:
        while not self.stop_event.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            name = DB.get_message_by_frame_id(msg.arbitration_id).name
            if name in ("PUMP_CMD", "EMCY_CONTROLLER"):
                assert e2e_ok(msg.arbitration_id, msg.data), f"bad E2E CRC in {name}: {msg.data.hex()}"
            with self.lock:
                self.frames.append(Frame(time.monotonic(), name, bytes(msg.data), decode(msg.arbitration_id, msg.data)))

    def of(self, name: str) -> list[Frame]:
        with self.lock:
            return [f for f in self.frames if f.name == name]

    def wait_for(self, name: str, pred: Callable[[dict], bool], timeout_s: float) -> Frame:
        """The first frame received from now on for which pred(signals) holds."""
        start = time.monotonic()
        deadline = start + timeout_s
        while time.monotonic() < deadline:
            for f in self.of(name):
                if f.t >= start and pred(f.signals):
                    return f
            time.sleep(0.01)
        last = self.of(name)[-3:]
        raise AssertionError(f"no {name} frame matching within {timeout_s} s; last: {[f.signals for f in last]}")

    def settle(self, quiet_s: float = 0.3, timeout_s: float = 5.0) -> None:
        """Waits until no frame arrived for quiet_s (the recorder has caught up after the sender stopped)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                last = self.frames[-1].t if self.frames else 0.0
            if time.monotonic() - last >= quiet_s:
                return
            time.sleep(0.05)

    def stop(self) -> None:
        self.stop_event.set()
        self.join(timeout=2.0)
        self.bus.shutdown()


@pytest.fixture()
def recorder() -> Iterator[Recorder]:
    r = Recorder()
    r.start()
    yield r
    r.stop()


@pytest.fixture()
def rig() -> Iterator[FakeRig]:
    r = FakeRig()
    r.start()
    yield r
    r.stop()


# The fake rig is a Python thread, inside User-Mode Linux on a shared machine: its answers can be tens of ms
# late. Tests that are not about a watchdog give the watchdogs room; the SAFE test uses its own timeout.
RELAXED = [
    "--set",
    "supervisor.level_timeout=1",
    "--set",
    "pump.fb_timeout=1",
    "--set",
    "supervisor.heartbeat_timeout=2",
    "--set",
    "pump.fb_time=5",
]


def start_controller(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [BIN, "--iface", IFACE, "--lcm-url", LCM_URL, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def stop_controller(proc: subprocess.Popen[str]) -> str:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    return err


def send_command(command: int, setpoint_cm: float = 0.0, algorithm: int = 0) -> None:
    msg = controller_command_t()
    msg.utime = 0
    msg.command = command
    msg.setpoint_cm = setpoint_cm
    msg.algorithm = algorithm
    lcm.LCM(LCM_URL).publish(CH_CMD, msg.encode())


def test_without_heartbeats_it_waits_with_the_pump_off(recorder: Recorder) -> None:
    rig = FakeRig(heartbeats=False)
    rig.start()
    try:
        proc = start_controller("--duration", "1.0")
        _, err = proc.communicate(timeout=20)
    finally:
        rig.stop()
    assert proc.returncode == 0, err
    recorder.settle()
    statuses = recorder.of("CTRL_STATUS")
    # Every 100 ms (the DBC's cycle) and on changes: about 10 in 1 s, fewer under load.
    assert 5 <= len(statuses) <= 40, (len(statuses), err)
    assert {f.signals["State"] for f in statuses} == {STATE["WAIT_FOR_NODES"]}
    cmds = recorder.of("PUMP_CMD")
    assert cmds and all(f.signals["Enable"] == 0 and f.signals["FlowCmd"] == 0 for f in cmds)
    # The alive counter of PUMP_CMD runs 0..14 without gaps.
    counters = [f.signals["Counter"] for f in cmds]
    assert all((b - a) % 15 == 1 for a, b in pairwise(counters)), counters
    # One SYNC per 10 ms period, counters consecutive modulo 256.
    syncs = [f.data[0] for f in recorder.of("SYNC")]
    # Fewer under load: a period that starts a whole period late is an overrun and its deadlines are skipped.
    assert 50 <= len(syncs) <= 102, (len(syncs), err)
    assert all((b - a) % 256 == 1 for a, b in pairwise(syncs))
    assert "WAIT_FOR_NODES" in err or "INIT -> WAIT_FOR_NODES" in err


def test_runs_then_goes_safe_when_levels_stop_and_resets_by_command(recorder: Recorder, rig: FakeRig) -> None:
    proc = start_controller(*RELAXED, "--set", "supervisor.level_timeout=0.3")
    try:
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 5.0)
        time.sleep(0.5)
        cmd = recorder.of("PUMP_CMD")[-1].signals
        # Levels at the operating point (H2 = 9 cm = setpoint): the bumpless start holds the steady flow.
        assert cmd["Enable"] == 1 and cmd["Mode"] == 0
        assert abs(cmd["FlowCmd"] - 95.64) < 2.0, cmd

        rig.levels = False
        safe = recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["SAFE"], 2.0)
        latency = safe.t - rig.last_level_s
        # level_timeout = 0.3 s in controller time; allow for scheduling inside the sandbox.
        assert 0.28 <= latency <= 0.6, latency
        assert safe.signals["Faults"] & CTRL_FAULT_LEVEL1_TIMEOUT
        time.sleep(0.1)
        emcys = [f.signals for f in recorder.of("EMCY_CONTROLLER") if f.t >= safe.t - 0.1]
        assert len(emcys) == 1, emcys
        emcy = emcys[0]
        assert emcy["ErrorCode"] == EMCY_E2E_FAILURE and emcy["Info"] == CTRL_FAULT_LEVEL1_TIMEOUT.bit_length(), emcy
        assert emcy["Severity"] == 3 and emcy["Node"] == 1
        time.sleep(0.1)
        after = [f.signals for f in recorder.of("PUMP_CMD") if f.t > safe.t + 0.02]
        assert after and all(s["Enable"] == 0 and s["FlowCmd"] == 0 and s["Mode"] == 1 for s in after)

        # A reset while the levels are still missing is refused; SAFE never ends by itself.
        send_command(controller_command_t.RESET)
        time.sleep(0.5)
        assert recorder.of("CTRL_STATUS")[-1].signals["State"] == STATE["SAFE"]
        rig.levels = True
        time.sleep(0.5)
        assert recorder.of("CTRL_STATUS")[-1].signals["State"] == STATE["SAFE"]
        t_reset = time.monotonic()
        send_command(controller_command_t.RESET)
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 2.0)
        time.sleep(0.1)
    finally:
        err = stop_controller(proc)
    reset_emcy = [f.signals for f in recorder.of("EMCY_CONTROLLER") if f.t > t_reset]
    assert reset_emcy and reset_emcy[0]["ErrorCode"] == EMCY_NO_ERROR, (reset_emcy, err)
    assert "reset refused: faults persist: LEVEL1_TIMEOUT, LEVEL2_TIMEOUT" in err, err
    assert "reset accepted" in err, err
    # Clean shutdown: the last command switches the pump off.
    recorder.settle()
    last = recorder.of("PUMP_CMD")[-1].signals
    assert last["Enable"] == 0 and last["FlowCmd"] == 0, last


def tank_bus(*args: str) -> str:
    """Runs one `tank-bus` command (a new sender process, E2E counter from 0 unless --counter)."""
    res = subprocess.run([TANK_BUS, *args, "--iface", IFACE], capture_output=True, text=True, timeout=10)
    assert res.returncode == 0, res
    return res.stdout


# The controller starts a new E2E sequence on an on-demand stream after 0.5 s of silence.
EVENT_GAP_S = 0.5


def test_reset_over_can_with_tank_bus(recorder: Recorder, rig: FakeRig) -> None:
    proc = start_controller(*RELAXED, "--set", "supervisor.level_timeout=0.3")
    try:
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 5.0)
        rig.levels = False
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["SAFE"], 2.0)
        # CTRL_CMD RESET while the levels are still missing: refused, SAFE stays.
        out = tank_bus("send-reset")
        assert out.startswith("sent CTRL_CMD command=RESET (E2E counter 0) on vcan0: 151#"), out
        time.sleep(0.3)
        assert recorder.of("CTRL_STATUS")[-1].signals["State"] == STATE["SAFE"]
        rig.levels = True
        time.sleep(EVENT_GAP_S + 0.3)
        assert recorder.of("CTRL_STATUS")[-1].signals["State"] == STATE["SAFE"]  # never by itself
        t_reset = time.monotonic()
        tank_bus("send-reset")  # a new process, counter 0 again: accepted after the gap
        run = recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 2.0)
        assert run.t - t_reset < 1.5
        # Within the gap a second sender needs another counter; the same one again is a duplicate.
        tank_bus("send-algorithm", "fuzzy", "--counter", "1")
        recorder.wait_for("CTRL_STATUS", lambda s: s["Algorithm"] == 1, 2.0)
        tank_bus("send-algorithm", "pid", "--counter", "1")
        time.sleep(0.3)
        assert recorder.of("CTRL_STATUS")[-1].signals["Algorithm"] == 1
        time.sleep(EVENT_GAP_S)
        tank_bus("send-algorithm", "pid")
        recorder.wait_for("CTRL_STATUS", lambda s: s["Algorithm"] == 0, 2.0)
    finally:
        err = stop_controller(proc)
    reset_emcy = [f.signals for f in recorder.of("EMCY_CONTROLLER") if f.t > t_reset]
    assert reset_emcy and reset_emcy[0]["ErrorCode"] == EMCY_NO_ERROR, (reset_emcy, err)
    assert "CAN CTRL_CMD: reset refused: faults persist: LEVEL1_TIMEOUT, LEVEL2_TIMEOUT" in err, err
    assert "CAN CTRL_CMD: reset accepted" in err, err
    assert "CAN CTRL_CMD: algorithm pid -> fuzzy (bumpless" in err, err
    assert "CAN CTRL_CMD: dropped: E2E REPEATED" in err, err
    assert "CAN CTRL_CMD: algorithm fuzzy -> pid (bumpless" in err, err


def test_two_send_setpoints_in_a_row_both_take_effect(recorder: Recorder, rig: FakeRig) -> None:
    proc = start_controller(*RELAXED)
    try:
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 5.0)
        tank_bus("send-setpoint", "10")
        first = recorder.wait_for("CTRL_STATUS", lambda s: abs(s["H2Setpoint"] - 10.0) < 1e-6, 2.0)
        time.sleep(max(0.0, EVENT_GAP_S + 0.1 - (time.monotonic() - first.t)))
        tank_bus("send-setpoint", "11")  # a second process, counter 0 as well
        recorder.wait_for("CTRL_STATUS", lambda s: abs(s["H2Setpoint"] - 11.0) < 1e-6, 2.0)
        tank_bus("send-setpoint", "12", "--counter", "1")  # at once: another counter
        recorder.wait_for("CTRL_STATUS", lambda s: abs(s["H2Setpoint"] - 12.0) < 1e-6, 2.0)
    finally:
        err = stop_controller(proc)
    assert "CAN SETPOINT_CMD: setpoint 9 cm -> 10 cm" in err, err
    assert "CAN SETPOINT_CMD: setpoint 10 cm -> 11 cm" in err, err
    assert "CAN SETPOINT_CMD: setpoint 11 cm -> 12 cm" in err, err
    assert "REPEATED" not in err, err


def test_setpoint_and_algorithm_commands_over_lcm_and_can(recorder: Recorder, rig: FakeRig) -> None:
    statuses: list[controller_status_t] = []
    lc = lcm.LCM(LCM_URL)
    lc.subscribe(CH_STATUS, lambda ch, data: statuses.append(controller_status_t.decode(data)))
    proc = start_controller(*RELAXED)
    try:
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 5.0)
        send_command(controller_command_t.SET_SETPOINT, setpoint_cm=10.0)
        recorder.wait_for("CTRL_STATUS", lambda s: abs(s["H2Setpoint"] - 10.0) < 1e-6, 2.0)
        # Outside setpoint.max: rejected, the old setpoint stays, the warning bit is shown.
        send_command(controller_command_t.SET_SETPOINT, setpoint_cm=25.0)
        rejected = recorder.wait_for("CTRL_STATUS", lambda s: s["Faults"] & CTRL_FAULT_SETPOINT_REJECTED, 2.0)
        assert abs(rejected.signals["H2Setpoint"] - 10.0) < 1e-6
        send_command(controller_command_t.SET_ALGORITHM, algorithm=1)
        recorder.wait_for("CTRL_STATUS", lambda s: s["Algorithm"] == 1, 2.0)
        # SETPOINT_CMD on CAN (E2E protected, from the HMI node).
        Sender(rig.bus).send("SETPOINT_CMD", {"H2Setpoint": 11.0})
        ok = recorder.wait_for("CTRL_STATUS", lambda s: abs(s["H2Setpoint"] - 11.0) < 1e-6, 2.0)
        assert not ok.signals["Faults"] & CTRL_FAULT_SETPOINT_REJECTED
        # A corrupted SETPOINT_CMD (bad CRC) is not carried out, and the controller says why.
        bad = bytearray(DB.encode_message("SETPOINT_CMD", {"CRC": 0, "Counter": 5, "H2Setpoint": 12.0}))
        bad[0] = payload_crc(ID["SETPOINT_CMD"], bytes(bad)) ^ 0xFF
        rig.bus.send(can.Message(arbitration_id=ID["SETPOINT_CMD"], data=bytes(bad), is_extended_id=False))
        time.sleep(0.3)
        assert abs(recorder.of("CTRL_STATUS")[-1].signals["H2Setpoint"] - 11.0) < 1e-6
        # The LCM status stream says the same (read until it caught up with the commands).
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not (
            statuses and statuses[-1].algorithm == 1 and abs(statuses[-1].setpoint_cm - 11.0) < 1e-9
        ):
            lc.handle_timeout(100)
    finally:
        err = stop_controller(proc)
    assert len(statuses) >= 5, err
    cycles = [s.cycle for s in statuses]
    assert all(b > a for a, b in pairwise(cycles))
    assert statuses[-1].state == STATE["RUN"] and statuses[-1].algorithm == 1
    assert abs(statuses[-1].setpoint_cm - 11.0) < 1e-9
    assert statuses[-1].pump_enable and statuses[-1].kp > 0.0
    assert "setpoint rejected, keeping 10 cm: setpoint 25 cm is outside the limits" in err, err
    assert "CAN SETPOINT_CMD rejected: E2E CRC mismatch" in err, err


def test_lockstep_runs_exact_periods_and_events(recorder: Recorder, rig: FakeRig, tmp_path: Path) -> None:
    events = tmp_path / "scenario.ev"
    events.write_text("# lockstep scenario\n0.5 setpoint.h2 10\n")
    # A lockstep timeout far above the fake rig's worst answer time: every period is answered.
    proc = start_controller(
        *RELAXED, "--time", "lockstep", "--duration", "1.0", "--events", str(events), "--set", "time.lockstep_timeout=5"
    )
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    recorder.settle()
    syncs = [f.data[0] for f in recorder.of("SYNC")]
    assert syncs == list(range(100)), syncs
    # CTRL_STATUS goes out every 100 ms (the DBC's cycle) and at once on a change; a period sends it before its
    # SYNC, so the SYNCs before a status are its period number.
    with recorder.lock:
        frames = list(recorder.frames)
    statuses, n_sync = [], 0
    for f in frames:
        if f.name == "SYNC":
            n_sync += 1
        elif f.name == "CTRL_STATUS":
            statuses.append((n_sync, f.signals))
    assert 10 <= len(statuses) <= 20, statuses
    # The event takes effect in the first period starting at or after 0.5 s: period 50.
    assert min(k for k, s in statuses if s["H2Setpoint"] == 10.0) == 50, statuses
    assert all(s["H2Setpoint"] == 9.0 for k, s in statuses if k < 50), statuses
    assert statuses[-1][1]["State"] == STATE["RUN"]
    assert "lockstep timeouts 0" in err, err
    last = recorder.of("PUMP_CMD")[-1].signals
    assert last["Enable"] == 0 and last["Mode"] == 1


def test_lockstep_without_plant_advances_on_the_wall_clock_timeout(recorder: Recorder) -> None:
    start = time.monotonic()
    proc = start_controller(
        "--time", "lockstep", "--duration", "0.2", "--time", "lockstep", "--set", "time.lockstep_timeout=0.02"
    )
    _, err = proc.communicate(timeout=30)
    elapsed = time.monotonic() - start
    assert proc.returncode == 0, err
    recorder.settle()
    assert len(recorder.of("SYNC")) == 20
    assert "lockstep timeouts 20" in err, err
    assert elapsed >= 0.4


def test_missing_interface_is_a_clear_error() -> None:
    proc = subprocess.run(
        [BIN, "--iface", "nosuchcan0", "--lcm-url", LCM_URL], capture_output=True, text=True, timeout=20
    )
    assert proc.returncode == 2
    assert "nosuchcan0" in proc.stderr and "does not exist" in proc.stderr, proc.stderr


def test_scaled_mode_runs_k_times_faster(recorder: Recorder, rig: FakeRig) -> None:
    start = time.monotonic()
    proc = start_controller(*RELAXED, "--time", "scaled", "--scale", "4", "--duration", "2")
    _, err = proc.communicate(timeout=30)
    elapsed = time.monotonic() - start
    assert proc.returncode == 0, err
    # 2 s of controller time at 4x: 0.5 s of wall-clock time (plus start-up), 200 periods of 2.5 ms wall
    # time (fewer if the loaded sandbox makes the controller skip deadlines, which it counts as overruns).
    assert 0.48 <= elapsed <= 1.5, elapsed
    recorder.settle()
    syncs = [f.data[0] for f in recorder.of("SYNC")]
    assert 60 <= len(syncs) <= 201, (len(syncs), err)
    assert all((b - a) % 256 == 1 for a, b in pairwise(syncs))
    assert "(duration reached)" in err, err
    assert STATE["RUN"] in {f.signals["State"] for f in recorder.of("CTRL_STATUS")}


def test_rt_option_never_fails(recorder: Recorder, rig: FakeRig) -> None:
    # With the privilege (root in the sandbox) SCHED_FIFO and mlockall apply silently; without it the
    # controller prints a warning and runs anyway. Either way it runs and exits 0.
    proc = start_controller(*RELAXED, "--rt", "--duration", "0.3")
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    for line in err.splitlines():
        if "--rt" in line:
            assert line.startswith("tank-controller: warning: --rt:"), line
    assert "(duration reached)" in err, err


def test_bus_going_down_is_ridden_through() -> None:
    # Issue 11 (campaign, bus-off): an interface that goes down (bus-off handling, `ip link set down`) used to end
    # the process without its final pump-off. Now frames are dropped while it is down, the watchdogs judge the
    # silence, and the controller goes on once the interface is up again; it still stops cleanly on a signal.
    proc = start_controller(*RELAXED)
    try:
        time.sleep(0.5)
        subprocess.run(["ip", "link", "set", IFACE, "down"], check=True)
        time.sleep(1.0)
        assert proc.poll() is None, "the controller exited while the interface was down"
    finally:
        subprocess.run(["ip", "link", "set", IFACE, "up"], check=True)
    time.sleep(1.0)
    assert proc.poll() is None, "the controller exited after the interface came back"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "vcan0 is down (ENETDOWN): frames are dropped until it is up again" in err, err
    assert "vcan0 is up again: frames go out" in err, err
    assert "(signal)" in err, err


def test_sighup_sends_pump_off_and_exits_0(recorder: Recorder, rig: FakeRig) -> None:
    # Issue 11 defect 7b: SIGHUP (terminal or ssh session gone) used to kill the process without pump-off.
    proc = start_controller(*RELAXED)
    recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 5.0)
    recorder.wait_for("PUMP_CMD", lambda s: s["Enable"] == 1, 2.0)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "(signal)" in err, err
    recorder.settle()
    last = recorder.of("PUMP_CMD")[-1].signals
    assert last["Enable"] == 0 and last["FlowCmd"] == 0 and last["Mode"] == 1


def test_lcm_receive_failure_does_not_stop_control(recorder: Recorder, rig: FakeRig, tmp_path: Path) -> None:
    # Issue 11 defect 7c: a failed LCM receive ended the control process. LCM's log-file provider in read
    # mode delivers the log's one event, then every receive fails (and every publish): control goes on.
    log = tmp_path / "one.lcmlog"
    ev = lcm.EventLog(str(log), "w", overwrite=True)
    ev.write_event(0, "UNRELATED", b"x")
    ev.close()
    proc = subprocess.Popen(
        [BIN, "--iface", IFACE, "--lcm-url", f"file://{log}?mode=r", *RELAXED, "--duration", "2.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "(duration reached)" in err, err
    # The first LCM failure is reported (a publish or the receive, whichever comes first), the rest counted.
    assert "control goes on without LCM" in err, err
    failures = [line for line in err.splitlines() if "LCM failures" in line]
    assert failures and int(failures[-1].rsplit(" ", 1)[1]) >= 2, err
    # Rate-limited: a few lines, not one per period.
    assert sum("LCM" in line for line in err.splitlines()) < 10, err
    recorder.settle()
    assert STATE["RUN"] in {f.signals["State"] for f in recorder.of("CTRL_STATUS")}
    assert len(recorder.of("SYNC")) >= 100, err


def test_lcm_commands_can_be_switched_off(recorder: Recorder, rig: FakeRig) -> None:
    # Issue 11 defect 7d: remote.lcm_commands = off refuses TANK_CONTROLLER_CMD even on vcan (auto would
    # accept it here: vcan0 is a virtual interface); the refusal is shown as REMOTE_REFUSED.
    proc = start_controller(*RELAXED, "--set", "remote.lcm_commands=off")
    try:
        recorder.wait_for("CTRL_STATUS", lambda s: s["State"] == STATE["RUN"], 5.0)
        send_command(controller_command_t.SET_SETPOINT, setpoint_cm=10.0)
        refused = recorder.wait_for("CTRL_STATUS", lambda s: s["Faults"] & CTRL_FAULT_REMOTE_REFUSED, 2.0)
        assert abs(refused.signals["H2Setpoint"] - 9.0) < 1e-6
    finally:
        err = stop_controller(proc)
    assert "LCM command SET_SETPOINT refused: remote.lcm_commands = off" in err, err
    assert "remote commands refused 1" in err, err
