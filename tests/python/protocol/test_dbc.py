"""The DBC itself: loads strictly, dumps, follows the E2E layout, and agrees with the table compiled into C."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from cantools.database.can import Database
from e2e_ref import crc8_j1850

NODES = {"CONTROLLER": 1, "PUMP": 2, "LEVEL1": 3, "LEVEL2": 4, "HMI": 5, "SWITCH": 6}


def _e2e(message) -> bool:
    attr = message.dbc.attributes.get("E2EProfile")
    return attr is not None and attr.definition.choices[attr.value] == "P11"


def test_nodes(db: Database) -> None:
    assert sorted(n.name for n in db.nodes) == sorted(NODES)


def test_cantools_dump_succeeds(dbc_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "cantools", "dump", str(dbc_path)], capture_output=True, text=True, check=True
    )
    assert "PUMP_FB" in out.stdout and "SyncEcho" in out.stdout


def test_every_frame_and_signal_is_documented(db: Database) -> None:
    for m in db.messages:
        assert m.comment, f"{m.name} has no CM_ comment"
        assert not m.is_extended_frame, m.name
        for s in m.signals:
            assert s.minimum is not None and s.maximum is not None, f"{m.name}.{s.name} lacks a range"
            assert s.byte_order == "little_endian", f"{m.name}.{s.name} is not Intel"
            if s.name not in ("CRC",):
                assert s.comment or s.choices, f"{m.name}.{s.name} has neither a comment nor a value table"


def test_e2e_layout(db: Database) -> None:
    for m in db.messages:
        if not _e2e(m):
            assert "CRC" not in [s.name for s in m.signals], m.name
            continue
        crc = m.get_signal_by_name("CRC")
        counter = m.get_signal_by_name("Counter")
        assert (crc.start, crc.length) == (0, 8), m.name
        assert (counter.start, counter.length, counter.minimum, counter.maximum) == (8, 4, 0, 14), m.name
        assert m.dbc.attributes["E2EDataID"].value == m.frame_id, m.name


def test_node_numbered_ids(db: Database) -> None:
    for name, number in NODES.items():
        assert db.get_message_by_name(f"EMCY_{name}").frame_id == 0x080 + number
        assert db.get_message_by_name(f"HEARTBEAT_{name}").frame_id == 0x700 + number
        assert db.get_message_by_name(f"EMCY_{name}").senders == [name]


def test_priority_order(db: Database) -> None:
    """Lower ID wins arbitration: SYNC/EMCY < switch states < PUMP_CMD < levels < PUMP_FB < setpoint < status <
    heartbeats."""
    order = [
        "SYNC",
        "EMCY_HMI",
        "EMCY_SWITCH",
        "LEVEL_SWITCH",
        "PUMP_CMD",
        "LEVEL1",
        "LEVEL2",
        "PUMP_FB",
        "SETPOINT_CMD",
        "CTRL_CMD",
        "CTRL_STATUS",
        "HEARTBEAT_CONTROLLER",
    ]
    ids = [db.get_message_by_name(n).frame_id for n in order]
    assert ids == sorted(ids)


def test_c_frame_table_matches_dbc(db: Database, tank_bus: Path) -> None:
    out = subprocess.run([str(tank_bus), "frames"], capture_output=True, text=True, check=True).stdout
    rows = [line.split() for line in out.splitlines()[1:]]
    assert len(rows) == len(db.messages)
    for frame_id, name, sender, dlc, e2e, cycle in rows:
        m = db.get_message_by_frame_id(int(frame_id, 16))
        assert m.name == name
        assert m.senders == [sender]
        assert m.length == int(dlc)
        assert _e2e(m) == (e2e == "yes"), name
        assert (m.cycle_time or 0) == int(cycle), name


def test_reference_crc_check_value() -> None:
    assert crc8_j1850(b"123456789") ^ 0xFF == 0x4B
