"""Frames produced by the C layer (via tank-bus encode) decode with cantools to the same physical values, and
frames encoded by cantools decode in C (tank-bus decode --log) with the expected values and E2E verdicts."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from cantools.database.can import Database
from e2e_ref import payload_crc

NODES = {"CONTROLLER": 1, "PUMP": 2, "LEVEL1": 3, "LEVEL2": 4, "HMI": 5, "SWITCH": 6}

# (frame, tank-bus encode keys, cantools signals expected); range edges and typical values.
CASES: list[tuple[str, dict[str, str], dict[str, float]]] = [
    ("SYNC", {"counter": "0"}, {"Counter": 0}),
    ("SYNC", {"counter": "255"}, {"Counter": 255}),
    ("PUMP_CMD", {"flow": "0", "enable": "0", "mode": "0"}, {"FlowCmd": 0.0, "Enable": 0, "Mode": 0}),
    ("PUMP_CMD", {"flow": "300", "enable": "1", "mode": "1"}, {"FlowCmd": 300.0, "Enable": 1, "Mode": 1}),
    ("PUMP_CMD", {"flow": "95.64", "enable": "1"}, {"FlowCmd": 95.64, "Enable": 1, "Mode": 0}),
    ("PUMP_CMD", {"flow": "0.01"}, {"FlowCmd": 0.01}),
    ("LEVEL1", {"level": "0"}, {"Level": 0.0, "UnderRange": 0, "OverRange": 0, "SensorFault": 0, "NotReady": 0}),
    ("LEVEL1", {"level": "50", "status": "2"}, {"Level": 50.0, "OverRange": 1, "UnderRange": 0}),
    ("LEVEL2", {"level": "13.601", "status": "5"}, {"Level": 13.601, "UnderRange": 1, "SensorFault": 1}),
    ("LEVEL2", {"level": "0.001", "status": "8"}, {"Level": 0.001, "NotReady": 1}),
    (
        "PUMP_FB",
        {"flow": "300", "state": "2", "faults": "15", "sync_echo": "255"},
        {
            "FlowAct": 300.0,
            "State": 2,
            "FaultWatchdog": 1,
            "FaultOverCurrent": 1,
            "FaultOverTemp": 1,
            "FaultDryRun": 1,
            "SyncEcho": 255,
        },
    ),
    (
        "PUMP_FB",
        {"flow": "95.6", "state": "1", "faults": "8", "sync_echo": "17"},
        {"FlowAct": 95.6, "State": 1, "FaultWatchdog": 0, "FaultDryRun": 1, "SyncEcho": 17},
    ),
    ("PUMP_FB", {"flow": "12.5", "state": "3"}, {"FlowAct": 12.5, "State": 3, "FaultWatchdog": 0}),
    ("LEVEL_SWITCH", {}, {"Tank1": 0, "Tank2": 0, "NotReady": 0}),
    ("LEVEL_SWITCH", {"tank1": "1", "tank2": "2", "not_ready": "1"}, {"Tank1": 1, "Tank2": 2, "NotReady": 1}),
    ("LEVEL_SWITCH", {"tank1": "2", "tank2": "1"}, {"Tank1": 2, "Tank2": 1, "NotReady": 0}),
    ("SETPOINT_CMD", {"h2": "0"}, {"H2Setpoint": 0.0}),
    ("SETPOINT_CMD", {"h2": "30"}, {"H2Setpoint": 30.0}),
    ("SETPOINT_CMD", {"h2": "9.99"}, {"H2Setpoint": 9.99}),
    ("CTRL_CMD", {"command": "1"}, {"Command": 1, "Algorithm": 0}),
    ("CTRL_CMD", {"command": "2", "algorithm": "1"}, {"Command": 2, "Algorithm": 1}),
    ("CTRL_CMD", {"command": "2", "algorithm": "0"}, {"Command": 2, "Algorithm": 0}),
    (
        "CTRL_STATUS",
        {"state": "3", "algorithm": "1", "h2_setpoint": "14", "faults": "4294967295"},
        {"State": 3, "Algorithm": 1, "H2Setpoint": 14.0, "Faults": 4294967295},
    ),
    (
        "CTRL_STATUS",
        {"state": "0", "algorithm": "0", "h2_setpoint": "0", "faults": "0"},
        {"State": 0, "Algorithm": 0, "H2Setpoint": 0.0, "Faults": 0},
    ),
]
for _name, _num in NODES.items():
    CASES.append((f"HEARTBEAT_{_name}", {"state": "127", "fault": "1"}, {"State": 127, "Fault": 1}))
    CASES.append((f"HEARTBEAT_{_name}", {"state": "5", "fault": "0"}, {"State": 5, "Fault": 0}))
    CASES.append(
        (
            f"EMCY_{_name}",
            {"code": "33360", "severity": "3", "info": "16777215"},
            {"ErrorCode": 33360, "Severity": 3, "Info": 16777215, "Node": _num},
        )
    )
    CASES.append(
        (
            f"EMCY_{_name}",
            {"code": "0", "severity": "0", "info": "0"},
            {"ErrorCode": 0, "Severity": 0, "Info": 0, "Node": _num},
        )
    )


def _encode(tank_bus: Path, frame: str, keys: dict[str, str], repeat: int = 1) -> list[tuple[int, bytes]]:
    args = [str(tank_bus), "encode", frame, "--repeat", str(repeat)] + [f"{k}={v}" for k, v in keys.items()]
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout
    frames = []
    for line in out.split():
        can_id, data = line.split("#")
        frames.append((int(can_id, 16), bytes.fromhex(data)))
    return frames


def _is_e2e(db: Database, frame_id: int) -> bool:
    return "CRC" in [s.name for s in db.get_message_by_frame_id(frame_id).signals]


@pytest.mark.parametrize("frame,keys,expected", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_c_encoding_decodes_in_cantools(
    db: Database, tank_bus: Path, frame: str, keys: dict[str, str], expected: dict[str, float]
) -> None:
    ((frame_id, data),) = _encode(tank_bus, frame, keys)
    message = db.get_message_by_name(frame)
    assert frame_id == message.frame_id
    assert len(data) == message.length
    decoded = db.decode_message(frame_id, data, decode_choices=False)
    for signal, value in expected.items():
        assert decoded[signal] == pytest.approx(value, abs=1e-9), f"{frame}.{signal}"
    if _is_e2e(db, frame_id):
        assert decoded["CRC"] == payload_crc(frame_id, data)
        assert decoded["Counter"] == 0


def test_alive_counter_sequence_and_crc(db: Database, tank_bus: Path) -> None:
    frames = _encode(tank_bus, "LEVEL1", {"level": "9"}, repeat=17)
    counters = [db.decode_message(i, d)["Counter"] for i, d in frames]
    assert counters == [*range(15), 0, 1]
    assert all(d[0] == payload_crc(i, d) for i, d in frames)


@pytest.mark.parametrize(
    "frame,key,value,signal",
    [
        ("PUMP_CMD", "flow", "300.01", "FlowCmd"),
        ("PUMP_CMD", "flow", "-0.01", "FlowCmd"),
        ("LEVEL1", "level", "50.001", "Level"),
        ("SETPOINT_CMD", "h2", "30.01", "H2Setpoint"),
        ("CTRL_CMD", "command", "0", "Command"),
        ("CTRL_CMD", "command", "3", "Command"),
        ("PUMP_FB", "state", "4", "State"),
        ("LEVEL_SWITCH", "tank1", "3", "Tank1"),
        ("LEVEL_SWITCH", "tank2", "3", "Tank2"),
        ("HEARTBEAT_PUMP", "state", "1", "State"),
        ("EMCY_PUMP", "info", "16777216", "Info"),
    ],
)
def test_c_refuses_out_of_range(tank_bus: Path, frame: str, key: str, value: str, signal: str) -> None:
    res = subprocess.run([str(tank_bus), "encode", frame, f"{key}={value}"], capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stdout == ""
    assert f"{frame}.{signal}" in res.stderr


def _cantools_frame(db: Database, name: str, signals: dict[str, float], counter: int) -> tuple[int, bytes]:
    message = db.get_message_by_name(name)
    values = {s.name: 0 for s in message.signals} | signals
    if "CRC" in values:
        values["Counter"] = counter
        data = bytearray(message.encode(values, strict=True))
        data[0] = payload_crc(message.frame_id, bytes(data))
        return message.frame_id, bytes(data)
    return message.frame_id, message.encode(values, strict=True)


def test_cantools_frames_decode_in_c(db: Database, tank_bus: Path, tmp_path: Path) -> None:
    lines = []
    t = 1734148800.0
    frames = [
        _cantools_frame(db, "LEVEL2", {"Level": 13.601}, 0),
        _cantools_frame(db, "LEVEL2", {"Level": 13.602}, 1),
        _cantools_frame(db, "LEVEL2", {"Level": 13.603}, 1),  # repeated counter
        _cantools_frame(db, "LEVEL2", {"Level": 13.604}, 4),  # 2, 3 lost
        _cantools_frame(db, "PUMP_FB", {"FlowAct": 95.64, "State": 1, "SyncEcho": 9}, 0),
        _cantools_frame(db, "SYNC", {"Counter": 10}, 0),
    ]
    corrupt_id, corrupt = _cantools_frame(db, "LEVEL2", {"Level": 13.605}, 5)
    frames.append((corrupt_id, bytes([corrupt[0] ^ 0xFF]) + corrupt[1:]))
    for i, (frame_id, data) in enumerate(frames):
        lines.append(f"({t + i * 0.001:.6f}) vcan0 {frame_id:03X}#{data.hex().upper()}")
    log = tmp_path / "bus.log"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    res = subprocess.run([str(tank_bus), "decode", "--log", str(log)], capture_output=True, text=True, check=True)
    out = res.stdout.splitlines()
    assert len(out) == len(frames)
    assert "LEVEL2" in out[0] and "level=13.601 cm" in out[0] and out[0].endswith("E2E=INITIAL")
    assert "level=13.602 cm" in out[1] and out[1].endswith("E2E=OK")
    assert out[2].endswith("E2E=REPEATED")
    assert "level=13.604 cm" in out[3] and out[3].endswith("E2E=WRONG_SEQUENCE")
    assert "flow=95.64 cm^3/s state=RUNNING" in out[4] and "sync_echo=9" in out[4]
    assert "SYNC" in out[5] and "counter=10" in out[5] and "E2E" not in out[5]
    assert "BAD: E2E CRC mismatch" in out[6] and out[6].endswith("E2E=CRC_ERROR")
    assert out[0].startswith("1734148800.000000 0x111")
    assert "0x111 LEVEL2" in res.stderr  # per-stream summary
