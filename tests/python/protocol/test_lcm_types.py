"""The LCM types generated at build time import from build/lcmtypes/python and round-trip."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest


def _module(build_dir: Path, name: str):
    if not (build_dir / "lcmtypes" / "python" / "tankhil" / "__init__.py").exists():
        pytest.fail(f"{build_dir}/lcmtypes/python/tankhil is missing: build first (it is part of the default build)")
    return importlib.import_module(f"tankhil.{name}")


def test_bus_stats_round_trip(build_dir: Path) -> None:
    bus_stats_t = _module(build_dir, "bus_stats_t").bus_stats_t
    bus_stream_t = _module(build_dir, "bus_stream_t").bus_stream_t
    msg = bus_stats_t()
    msg.utime = 1_000_000
    msg.node = "CONTROLLER"
    msg.iface = "vcan0"
    msg.error_frames = 3
    stream = bus_stream_t()
    stream.name = "LEVEL1"
    stream.can_id = 0x110
    stream.rx = True
    stream.frames = 100
    stream.e2e_ok = 98
    stream.e2e_lost_frames = 2
    msg.streams = [stream]
    msg.num_streams = 1
    back = bus_stats_t.decode(msg.encode())
    assert back.node == "CONTROLLER" and back.iface == "vcan0" and back.error_frames == 3
    assert back.num_streams == 1
    assert back.streams[0].name == "LEVEL1" and back.streams[0].can_id == 0x110 and back.streams[0].rx
    assert back.streams[0].e2e_lost_frames == 2


def test_contract_fields_exist(build_dir: Path) -> None:
    """Field names the processes and scripts rely on (docs/contracts.md section 3)."""
    status = _module(build_dir, "controller_status_t").controller_status_t()
    for field in (
        "utime",
        "cycle",
        "setpoint_cm",
        "h1_cm",
        "h2_cm",
        "q_cmd_cm3s",
        "kp",
        "ki",
        "kd",
        "state",
        "algorithm",
        "fault_bits",
        "safe_cause",
    ):
        assert hasattr(status, field), field
    truth = _module(build_dir, "plant_truth_t").plant_truth_t()
    for field in ("utime", "sample", "h1_cm", "h2_cm", "q_pump_cm3s", "a1", "a2", "a3", "cvode_steps"):
        assert hasattr(truth, field), field
    cmd = _module(build_dir, "controller_command_t").controller_command_t
    assert (cmd.SET_SETPOINT, cmd.RESET, cmd.SET_ALGORITHM) == (1, 2, 3)
