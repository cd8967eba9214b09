"""tank-controller with rig.profile = cia401 against an independent CANopen stack (CTest label "vcan"; run inside
scripts/vcan-sandbox): the Python `canopen` package's LocalNode plays the CiA 401 I/O module with the object
dictionary of cia401_module.eds (its SDO server and NMT slave are the package's; this file adds what a module's
firmware does: the boot-up after a reset, TPDO1 on SYNC from the mapping the master wrote, RPDO1 into 0x6411).

Checked: the NMT reset and start, the SDO start-up writes arriving in the object dictionary, the PDO exchange
(levels in, pump reference out) with the controller reaching RUN, and the reaction to a lost heartbeat (SAFE with
the heartbeat trips, output 0). docs/real-rig.md, "CANopen CiA 401 I/O module".
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import canopen
import pytest
from fake_rig import ID, IFACE, decode, value

BIN = os.environ.get("TANK_CONTROLLER_BIN", "build/bin/tank-controller")
BUILD = Path(os.environ.get("TANK_BUILD_DIR", "build"))
sys.path.insert(0, str(BUILD / "lcmtypes" / "python"))
from tankhil import controller_status_t  # noqa: E402  (generated at build time)

EDS = Path(__file__).resolve().parent / "cia401_module.eds"
NODE = 32
LCM_URL = "udpm://239.255.76.67:7761?ttl=0"
STATE = {name: value("CTRL_STATUS", "State", name) for name in ("WAIT_FOR_NODES", "RUN", "SAFE")}
HB_BITS = (
    controller_status_t.FAULT_HB_PUMP
    | controller_status_t.FAULT_HB_LEVEL1
    | controller_status_t.FAULT_HB_LEVEL2
    | controller_status_t.FAULT_HH_SWITCH
)
# The steady state of the rig at H2 = 9 cm (docs/experiments.md) as transmitter currents, 1 count = 1 uA, span
# 0..50 cm = 4..20 mA (the [cia401] defaults).
RAW_H1 = round(1000 * (4.0 + 16.0 * 13.6 / 50.0))
RAW_H2 = round(1000 * (4.0 + 16.0 * 9.0 / 50.0))
# The python module runs inside User-Mode Linux on a shared machine: watchdogs get room (the controller's vcan test
# does the same); the heartbeat loss is then seen after 2 s.
RELAXED = [
    "--set",
    "supervisor.level_timeout=1",
    "--set",
    "supervisor.switch_timeout=1",
    "--set",
    "pump.fb_timeout=1",
    "--set",
    "supervisor.heartbeat_timeout=2",
    "--set",
    "pump.fb_time=5",
]
# No plant behind this module: its levels stay where the test puts them while the pump command moves, which the
# level monitor rightly calls implausible. The checks run against the emulator's plant in the cia401 `hil run`.
NO_PLANT = [
    "--set",
    "plausibility.frozen=false",
    "--set",
    "plausibility.consistency=false",
    "--set",
    "plausibility.residual=false",
    "--set",
    "plausibility.rate=false",
]

pytestmark = pytest.mark.vcan


class Module:
    """The CiA 401 module: canopen.LocalNode plus the firmware's part."""

    def __init__(self) -> None:
        self.network = canopen.Network()
        self.network.connect(interface="socketcan", channel=IFACE)
        self.node = canopen.LocalNode(NODE, str(EDS))
        self.network.add_node(self.node)
        self.nmt_commands: list[int] = []
        self.writes: list[tuple[int, int, bytes]] = []
        self.rpdos: list[tuple[float, int]] = []
        self.tpdos = 0
        self.lock = threading.Lock()
        self.node.sdo[0x6401][1].raw = RAW_H1
        self.node.sdo[0x6401][2].raw = RAW_H2
        self.node.sdo[0x6000][1].raw = 0x03  # both float switches closed: healthy
        self.node.add_write_callback(self._on_write)
        self.network.subscribe(0x000, self._on_nmt)
        self.network.subscribe(0x080, self._on_sync)
        self.network.subscribe(0x200 + NODE, self._on_rpdo)
        self.node.nmt.send_command(0x80)  # power-on: boot-up, then PRE-OPERATIONAL

    def _on_write(self, index: int, subindex: int, od: object, data: bytes) -> None:
        with self.lock:
            self.writes.append((index, subindex, bytes(data)))

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        cmd, node = data[0], data[1]
        if node not in (0, NODE):
            return
        with self.lock:
            self.nmt_commands.append(cmd)
        if cmd in (0x81, 0x82):
            # The firmware restarts its communication: boot-up message, then PRE-OPERATIONAL.
            self.node.nmt.send_command(0x82)
            self.node.nmt.send_command(0x80)

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        od = self.node.sdo
        if self.node.nmt.state != "OPERATIONAL" or od[0x1800][1].raw & 0x80000000 or od[0x1800][2].raw != 1:
            return
        payload = b""
        for sub in range(1, od[0x1A00][0].raw + 1):
            entry = od[0x1A00][sub].raw
            index, subindex, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
            fmt = {8: "<B", 16: "<h"}[bits]
            payload += struct.pack(fmt, od[index][subindex].raw)
        self.network.send_message(od[0x1800][1].raw & 0x7FF, payload)
        self.tpdos += 1

    def _on_rpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self.node.nmt.state != "OPERATIONAL" or len(data) < 2:
            return
        raw = struct.unpack_from("<h", bytes(data))[0]
        self.node.sdo[0x6411][1].raw = raw
        with self.lock:
            self.rpdos.append((time.monotonic(), raw))

    def stop(self) -> None:
        self.node.nmt.stop_heartbeat()
        self.network.disconnect()


class Status(threading.Thread):
    """CTRL_STATUS frames of the controller: (time, State, Faults)."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.bus = can.Bus(
            interface="socketcan", channel=IFACE, can_filters=[{"can_id": ID["CTRL_STATUS"], "can_mask": 0x7FF}]
        )
        self.frames: list[tuple[float, int, int]] = []
        self.lock = threading.Lock()
        self.stop_event = threading.Event()

    def run(self) -> None:
        while not self.stop_event.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is not None:
                s = decode(msg.arbitration_id, msg.data)
                with self.lock:
                    self.frames.append((time.monotonic(), int(s["State"]), int(s["Faults"])))

    def wait_state(self, state: int, timeout_s: float) -> tuple[float, int, int]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                hit = [f for f in self.frames if f[1] == state]
            if hit:
                return hit[0]
            time.sleep(0.02)
        with self.lock:
            last = self.frames[-3:]
        raise AssertionError(f"no CTRL_STATUS with State {state} within {timeout_s} s; last (t, state, faults): {last}")

    def stop(self) -> None:
        self.stop_event.set()
        self.join(timeout=2.0)
        self.bus.shutdown()


@pytest.fixture()
def module() -> Iterator[Module]:
    m = Module()
    yield m
    m.stop()


@pytest.fixture()
def status() -> Iterator[Status]:
    s = Status()
    s.start()
    yield s
    s.stop()


def test_cia401_module_start_up_pdos_and_heartbeat_loss(module: Module, status: Status) -> None:
    proc = subprocess.Popen(
        [
            BIN,
            "--iface",
            IFACE,
            "--lcm-url",
            LCM_URL,
            "--set",
            "rig.profile=cia401",
            "--setpoint",
            "9",
            *RELAXED,
            *NO_PLANT,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    err = ""
    try:
        try:
            run = status.wait_state(STATE["RUN"], 15.0)
        except AssertionError:
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=10)
            raise AssertionError(f"controller never reached RUN; its log:\n{err[-3000:]}") from None
        # NMT: reset communication first, start last.
        with module.lock:
            nmt = list(module.nmt_commands)
            writes = list(module.writes)
        assert nmt[0] == 0x82 and 0x01 in nmt, nmt
        od = module.node.sdo
        # The SDO start-up writes arrived in the object dictionary.
        assert od[0x1017].raw == 100
        assert od[0x1016][1].raw == (1 << 16) | 1250  # cia401.consumer: 2.5 periods of our 500 ms heartbeat
        assert od[0x1800][1].raw == 0x180 + NODE and od[0x1800][2].raw == 1
        assert [od[0x1A00][i].raw for i in range(4)] == [3, 0x64010110, 0x64010210, 0x60000108]
        assert od[0x1400][1].raw == 0x200 + NODE and od[0x1400][2].raw == 1
        assert [od[0x1600][i].raw for i in range(2)] == [1, 0x64110110]
        assert od[0x6443][1].raw == 1 and od[0x6444][1].raw == 0
        # The last configuration's 18 writes, in the master's order (a slow answer may have made it retry).
        order = [(index, sub) for index, sub, _ in writes if index != 0x6411][-18:]  # 0x6411: the RPDOs
        assert order[0] == (0x1017, 0) and order[-1] == (0x1016, 1), order
        assert order[1:3] == [(0x1800, 1), (0x1A00, 0)], order
        # PDO exchange: TPDOs on SYNC, and in RUN the controller drives the output near the steady 95.64 cm^3/s
        # (raw 100 per cm^3/s).
        time.sleep(2.0)
        assert module.tpdos > 50
        with module.lock:
            in_run = [raw for t, raw in module.rpdos if t > run[0] + 0.5]
        assert in_run, "no RPDO in RUN"
        assert 8000 <= in_run[-1] <= 11000, in_run[-5:]
        # Heartbeat lost (the module goes on sending TPDOs): SAFE through the heartbeat trips, output 0.
        t_loss = time.monotonic()
        module.node.nmt.stop_heartbeat()
        safe = status.wait_state(STATE["SAFE"], 6.0)
        assert safe[0] - t_loss < 4.0
        assert safe[2] & HB_BITS, hex(safe[2])
        time.sleep(0.5)
        with module.lock:
            after = [raw for t, raw in module.rpdos if t > safe[0] + 0.05]
        assert all(raw == 0 for raw in after), after[:5]
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=10)
        print(err[-4000:])  # shown by pytest when the test fails
    assert proc.returncode == 0, err
    assert "heartbeat lost" in err, err[-3000:]
