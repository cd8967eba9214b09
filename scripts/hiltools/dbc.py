"""Value tables of the rig's DBC (protocol/tank_rig.dbc, the one source of the CAN protocol), read with cantools.

The controller's states and algorithms are numbered as in CTRL_STATUS's value tables; controller_status_t
carries the same numbers (docs/contracts.md).
"""

from __future__ import annotations

import functools
import importlib.util
import re
from pathlib import Path

import cantools
from cantools.database.can import Database

from . import config_doc

REPO = Path(__file__).resolve().parents[2]
DBC_PATH = REPO / "protocol" / "tank_rig.dbc"


@functools.cache
def database() -> Database:
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    if not isinstance(db, Database):
        raise TypeError(f"{DBC_PATH}: not a CAN database")
    return db


@functools.cache
def layout_hash() -> str:
    """SHA-256 (hex) of the DBC's frame layout, by protocol/tools/dbc_layout.py: the one definition, which also
    generates the first 32 bits into the C (TANK_RIG_LAYOUT_HASH) that every node announces in NODE_INFO."""
    path = REPO / "protocol" / "tools" / "dbc_layout.py"
    spec = importlib.util.spec_from_file_location("tank_dbc_layout", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path}: cannot load")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return str(module.layout_hash(database()))


def layout_hash32() -> int:
    """The 32 bits of layout_hash() a node announces (NODE_INFO LayoutHash)."""
    return int(layout_hash()[:8], 16)


def protocol_version() -> tuple[int, int]:
    """(major, minor) of the DBC's VERSION "major.minor" (NODE_INFO ProtocolMajor/ProtocolMinor)."""
    m = re.fullmatch(r"(\d+)\.(\d+)", database().version or "")
    if m is None:
        raise LookupError(f'{DBC_PATH}: VERSION "{database().version}" is not "major.minor"')
    return int(m.group(1)), int(m.group(2))


@functools.cache
def value_table(message: str, signal: str) -> dict[int, str]:
    """Raw value -> name of a signal's value table, e.g. value_table('CTRL_STATUS', 'State')[3] == 'SAFE'."""
    sig = database().get_message_by_name(message).get_signal_by_name(signal)
    if not sig.choices:
        raise LookupError(f"{DBC_PATH}: {message}.{signal} has no value table")
    return {int(v): str(name) for v, name in sorted(sig.choices.items())}


def state_names() -> dict[int, str]:
    """The controller's states: 0 INIT, 1 WAIT_FOR_NODES, 2 RUN, 3 SAFE."""
    return value_table("CTRL_STATUS", "State")


def state_value(name: str) -> int:
    """The number of a state by its DBC name, e.g. state_value('SAFE') == 3."""
    for value, n in state_names().items():
        if n == name:
            return value
    raise LookupError(f"{DBC_PATH}: CTRL_STATUS.State has no value '{name}' (has {', '.join(state_names().values())})")


@functools.cache
def algorithm_names() -> dict[int, str]:
    """Algorithm number -> the name the tools and the controller's config use (control.algorithm: pid, fuzzy).

    The numbers are CTRL_STATUS Algorithm's; the config enum lists the same algorithms in the same order."""
    values = sorted(value_table("CTRL_STATUS", "Algorithm"))
    names = config_doc.choices("controller", "control.algorithm")
    if len(values) != len(names):
        raise LookupError(
            f"{DBC_PATH}: CTRL_STATUS.Algorithm has {len(values)} values, the controller's "
            f"control.algorithm {len(names)} ({', '.join(names)})"
        )
    return dict(zip(values, names, strict=True))
