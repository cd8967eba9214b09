"""The generated C sources agree with their single sources: frame IDs, DLCs and value tables of tank_rig.h
with the DBC (read by cantools), tank_channels.h with protocol/lcm/channels.json, and the fault-bit constants
of controller_status_t.lcm (as lcm-gen gives them to C and Python) with each other, with CTRL_FAULT_TRIP_MASK
and with the table in docs/controller.md.

Each check is a function returning the problems it finds, so that the tests below can also show that it
reports a broken input (a check that can never fail would prove nothing)."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest
from cantools.database.can import Database
from cantools.database.can.c_source import camel_to_snake_case

DEFINE = re.compile(r"^#define[ \t]+(\w+)[ \t]+(.+?)[ \t]*$", re.M)


def c_defines(text: str) -> dict[str, str]:
    return {m.group(1): m.group(2) for m in DEFINE.finditer(text)}


def c_int(value: str) -> int:
    """'(0x110u)', '(8u)', '0x7FFF' -> int."""
    return int(value.strip("()").rstrip("uU"), 0)


def macro(*parts: str) -> str:
    """cantools generate_c_source's name: ('CTRL_STATUS', 'State', 'SAFE') -> TANK_RIG_CTRL_STATUS_STATE_SAFE."""
    return "_".join(["TANK_RIG", *(camel_to_snake_case(p).upper() for p in parts)])


# ---- DBC vs tank_rig.h ----------------------------------------------------------------------------------


def frame_problems(db: Database, defines: dict[str, str]) -> list[str]:
    problems = []
    for msg in db.messages:
        for suffix, want in (("FRAME_ID", msg.frame_id), ("LENGTH", msg.length)):
            name = f"{macro(msg.name)}_{suffix}"
            if name not in defines:
                problems.append(f"{name} missing")
            elif c_int(defines[name]) != want:
                problems.append(f"{name} = {defines[name]}, DBC says {want}")
    return problems


def choice_problems(db: Database, defines: dict[str, str]) -> list[str]:
    problems = []
    expected: dict[str, int] = {}
    for msg in db.messages:
        for sig in msg.signals:
            for value, choice in (sig.choices or {}).items():
                expected[f"{macro(msg.name, sig.name, str(choice))}_CHOICE"] = int(value)
    for name, value in expected.items():
        if name not in defines:
            problems.append(f"{name} missing")
        elif c_int(defines[name]) != value:
            problems.append(f"{name} = {defines[name]}, DBC says {value}")
    for name in sorted(n for n in defines if n.endswith("_CHOICE") and n not in expected):
        problems.append(f"{name} is not a value of the DBC")
    return problems


def table(db: Database, frame: str, signal: str) -> dict[int, str]:
    sig = db.get_message_by_name(frame).get_signal_by_name(signal)
    return {int(v): str(n) for v, n in (sig.choices or {}).items()}


def shared_table_problems(db: Database) -> list[str]:
    """rig.h takes each table from one frame (EMCY_CONTROLLER, HEARTBEAT_PUMP, CTRL_STATUS); the others must
    carry the same table, and the node-numbered IDs must follow the NodeId table."""
    problems = []
    groups = [
        (
            "EMCY_CONTROLLER",
            ("Node", "Severity", "ErrorCode"),
            [f"EMCY_{n}" for n in ("PUMP", "LEVEL1", "LEVEL2", "HMI")],
        ),
        ("HEARTBEAT_PUMP", ("State",), [f"HEARTBEAT_{n}" for n in ("CONTROLLER", "LEVEL1", "LEVEL2", "HMI")]),
        ("CTRL_STATUS", ("Algorithm",), ["CTRL_CMD"]),
    ]
    for source, signals, others in groups:
        for signal in signals:
            for other in others:
                if table(db, other, signal) != table(db, source, signal):
                    problems.append(f"{other}.{signal} has another value table than {source}.{signal}")
    for value, node in table(db, "EMCY_CONTROLLER", "Node").items():
        for frame, base in ((f"EMCY_{node}", 0x080), (f"HEARTBEAT_{node}", 0x700)):
            if db.get_message_by_name(frame).frame_id != base + value:
                problems.append(f"{frame} is not 0x{base:03X} + node {value}")
    return problems


@pytest.fixture(scope="module")
def rig_defines(build_dir: Path) -> dict[str, str]:
    header = build_dir / "protocol" / "gen" / "tank_rig.h"
    if not header.exists():
        pytest.fail(f"{header} is missing: build first (cmake --build {build_dir})")
    return c_defines(header.read_text())


def test_frame_ids_and_dlcs_match_the_dbc(db: Database, rig_defines: dict[str, str]) -> None:
    assert frame_problems(db, rig_defines) == []


def test_value_tables_match_the_dbc(db: Database, rig_defines: dict[str, str]) -> None:
    assert choice_problems(db, rig_defines) == []


def test_tables_rig_h_reads_from_one_frame_are_the_same_everywhere(db: Database) -> None:
    assert shared_table_problems(db) == []


def test_dbc_checks_report_a_difference(db: Database, rig_defines: dict[str, str]) -> None:
    broken = dict(rig_defines)
    broken[macro("LEVEL1") + "_FRAME_ID"] = "(0x112u)"
    broken[macro("PUMP_FB") + "_LENGTH"] = "(7u)"
    del broken[macro("CTRL_STATUS", "State", "SAFE") + "_CHOICE"]
    broken[macro("CTRL_CMD", "Command", "RESET") + "_CHOICE"] = "(3u)"
    broken["TANK_RIG_CTRL_CMD_COMMAND_STOP_CHOICE"] = "(4u)"
    assert len(frame_problems(db, broken)) == 2
    assert len(choice_problems(db, broken)) == 3


# ---- channels.json vs tank_channels.h -------------------------------------------------------------------


def channel_problems(channels: dict[str, str], defines: dict[str, str]) -> list[str]:
    expected = {f"TANK_CHANNEL_{k}": json.dumps(v) for k, v in channels.items() if not k.startswith("_")}
    got = {k: v for k, v in defines.items() if k.startswith("TANK_CHANNEL_")}
    problems = [f"{k} = {got.get(k)}, channels.json says {v}" for k, v in expected.items() if got.get(k) != v]
    problems += [f"{k} is not in channels.json" for k in sorted(set(got) - set(expected))]
    return problems


@pytest.fixture(scope="module")
def channels(repo_dir: Path) -> dict[str, str]:
    data = json.loads((repo_dir / "protocol" / "lcm" / "channels.json").read_text())
    assert isinstance(data, dict)
    return data


def test_tank_channels_h_matches_channels_json(build_dir: Path, channels: dict[str, str]) -> None:
    header = build_dir / "protocol" / "channels" / "tank_channels.h"
    if not header.exists():
        pytest.fail(f"{header} is missing: configure first (cmake -S . -B {build_dir})")
    defines = c_defines(header.read_text())
    assert channel_problems(channels, defines) == []
    assert len([k for k in channels if not k.startswith("_")]) >= 4


def test_channel_check_reports_a_difference(channels: dict[str, str]) -> None:
    good = {f"TANK_CHANNEL_{k}": json.dumps(v) for k, v in channels.items() if not k.startswith("_")}
    assert channel_problems(channels, good) == []
    renamed = dict(good, TANK_CHANNEL_BUS_STATS='"TANK_BUS_STATISTICS"', TANK_CHANNEL_EXTRA='"X"')
    assert len(channel_problems(channels, renamed)) == 2


# ---- fault bits: controller_status_t.lcm, lcm-gen's C and Python, supervisor.h, docs -----------------------

LCM_CONST = re.compile(r"const\s+int32_t\s+FAULT_(\w+)\s*=\s*(0x[0-9A-Fa-f]+|\d+)\s*;")
DOC_ROW = re.compile(r"^\| (\d+) \| ([A-Z0-9_]+) \| (trip|warning) \|", re.M)


def fault_problems(faults: dict[str, int], doc_rows: dict[int, tuple[str, str]]) -> list[str]:
    """faults: name -> value of the FAULT_* constants, TRIP_MASK included; doc_rows: bit -> (name, kind)."""
    problems = []
    bits = {n: v for n, v in faults.items() if n != "TRIP_MASK"}
    seen: dict[int, str] = {}
    for name, value in bits.items():
        if value <= 0 or value & (value - 1):
            problems.append(f"FAULT_{name} = {value:#x} is not a single bit")
        elif value in seen:
            problems.append(f"FAULT_{name} = {value:#x} is also FAULT_{seen[value]}")
        seen.setdefault(value, name)
    trips = 0
    for name, value in bits.items():
        bit = value.bit_length() - 1
        row = doc_rows.get(bit)
        if row is None or row[0] != name:
            problems.append(f"FAULT_{name} (bit {bit}): docs/controller.md says {row}")
        elif row[1] == "trip":
            trips |= value
    if faults.get("TRIP_MASK") != trips:
        problems.append(f"FAULT_TRIP_MASK = {faults.get('TRIP_MASK', 0):#x}, the trip bits make {trips:#x}")
    for bit in sorted(set(doc_rows) - {v.bit_length() - 1 for v in bits.values()}):
        problems.append(f"docs/controller.md lists bit {bit} {doc_rows[bit][0]}, no FAULT_ constant has it")
    return problems


@pytest.fixture(scope="module")
def lcm_faults(repo_dir: Path) -> dict[str, int]:
    text = (repo_dir / "protocol" / "lcm" / "controller_status_t.lcm").read_text()
    return {m.group(1): int(m.group(2), 0) for m in LCM_CONST.finditer(text)}


@pytest.fixture(scope="module")
def doc_rows(repo_dir: Path) -> dict[int, tuple[str, str]]:
    text = (repo_dir / "docs" / "controller.md").read_text()
    return {int(m.group(1)): (m.group(2), m.group(3)) for m in DOC_ROW.finditer(text)}


def test_fault_constants_are_unique_single_bits_and_trip_mask_is_the_trips(
    lcm_faults: dict[str, int], doc_rows: dict[int, tuple[str, str]]
) -> None:
    assert len(lcm_faults) > 10
    assert fault_problems(lcm_faults, doc_rows) == []


def test_fault_check_reports_a_difference(lcm_faults: dict[str, int], doc_rows: dict[int, tuple[str, str]]) -> None:
    assert len(fault_problems(dict(lcm_faults, HB_PUMP=lcm_faults["HB_LEVEL1"]), doc_rows)) >= 1
    assert len(fault_problems(dict(lcm_faults, ALGORITHM=0x6000), doc_rows)) >= 1
    assert len(fault_problems(dict(lcm_faults, TRIP_MASK=0x3FFF), doc_rows)) == 1
    assert len(fault_problems(dict(lcm_faults, NEW_WARNING=1 << 31), doc_rows)) == 1


def test_lcm_gen_gives_c_and_python_the_same_constants(build_dir: Path, lcm_faults: dict[str, int]) -> None:
    header = c_defines((build_dir / "lcmtypes" / "c" / "tankhil_controller_status_t.h").read_text())
    in_c = {
        k.removeprefix("TANKHIL_CONTROLLER_STATUS_T_FAULT_"): c_int(v)
        for k, v in header.items()
        if k.startswith("TANKHIL_CONTROLLER_STATUS_T_FAULT_")
    }
    assert in_c == lcm_faults
    path = build_dir / "lcmtypes" / "python" / "tankhil" / "controller_status_t.py"
    spec = importlib.util.spec_from_file_location("tankhil_controller_status_t", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    cls = module.controller_status_t
    assert {name: getattr(cls, f"FAULT_{name}") for name in lcm_faults} == lcm_faults


def test_supervisor_h_takes_every_bit_from_the_lcm_constants(repo_dir: Path, lcm_faults: dict[str, int]) -> None:
    text = (repo_dir / "controller" / "supervisor.h").read_text()
    derived = set(re.findall(r"^#define\s+CTRL_FAULT_(\w+)\s+CTRL_FAULT_BIT_\(\1\)\s*$", text, re.M))
    declared = set(re.findall(r"^#define\s+CTRL_FAULT_(\w+)\s", text, re.M)) - {"BIT_"}
    assert declared == derived, f"CTRL_FAULT_* written by hand: {sorted(declared - derived)}"
    assert derived == set(lcm_faults)
