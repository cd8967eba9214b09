"""What the two bus suites (tests/integration/controller and tests/integration/plant) share to play rig nodes
with python-can: the DBC with frame IDs, raw decoding, E2E-protected sending and the LCM channel names.

Environment: TANK_DBC (the DBC file; default protocol/tank_rig.dbc).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import can
import cantools
from cantools.database.can import Database
from e2e_ref import protect

from hiltools import lcmtypes

REPO = Path(__file__).resolve().parents[2]
IFACE = "vcan0"
DBC = os.environ.get("TANK_DBC", str(REPO / "protocol" / "tank_rig.dbc"))
_db = cantools.database.load_file(DBC)
assert isinstance(_db, Database)
DB: Database = _db
ID = {m.name: m.frame_id for m in DB.messages}
CH_STATUS = lcmtypes.CH_STATUS
CH_CMD = lcmtypes.CH_CMD
CH_TRUTH = lcmtypes.CH_TRUTH


def decode(frame_id: int, data: bytes | bytearray) -> dict[str, Any]:
    """Signals as raw numbers (value tables would turn states into names)."""
    signals = DB.decode_message(frame_id, bytes(data), decode_choices=False)
    assert isinstance(signals, dict)
    return signals


def value(message: str, signal: str, name: str) -> int:
    """A raw value by its name in the DBC's value table, e.g. value('CTRL_STATUS', 'State', 'SAFE') == 3."""
    choices = DB.get_message_by_name(message).get_signal_by_name(signal).choices
    for raw, n in (choices or {}).items():
        if str(n) == name:
            return int(raw)
    raise KeyError(f"{message}.{signal} has no value '{name}'")


class Sender:
    """Encodes DBC frames, with the E2E CRC and a per-stream alive counter (0..14) where the frame has them."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.counters: dict[str, int] = {}

    def send(self, name: str, signals: dict[str, float]) -> None:
        msg = DB.get_message_by_name(name)
        if "CRC" in [s.name for s in msg.signals]:
            counter = self.counters.get(name, 0)
            self.counters[name] = (counter + 1) % 15
            data = protect(msg.frame_id, DB.encode_message(name, {"CRC": 0, "Counter": counter, **signals}))
        else:
            data = bytes(DB.encode_message(name, signals))
        self.bus.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))
