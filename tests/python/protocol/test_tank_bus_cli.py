"""tank-bus on the host (no bus): help texts, usage errors with exit status 2, log decoding edge cases."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest


def _run(tank_bus: Path, *args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(tank_bus), *args], capture_output=True, text=True, input=stdin, timeout=30)


@pytest.mark.parametrize(
    "args",
    [
        ["--help"],
        ["decode", "--help"],
        ["send-setpoint", "--help"],
        ["send-reset", "--help"],
        ["send-algorithm", "--help"],
        ["encode", "--help"],
        ["frames", "--help"],
    ],
)
def test_help(tank_bus: Path, args: list[str]) -> None:
    res = _run(tank_bus, *args)
    assert res.returncode == 0
    assert res.stdout.startswith("Usage:")


@pytest.mark.parametrize(
    "args,message",
    [
        ([], "Usage:"),
        (["nonsense"], "unknown command 'nonsense'"),
        (["decode"], "exactly one of --iface NAME or --log FILE"),
        (["decode", "--iface", "vcan0", "--log", "x.log"], "exactly one of"),
        (["decode", "--log", "x.log", "--count", "-3"], "--count '-3'"),
        (["decode", "--log", "x.log", "--timeout-ms", "0"], "--timeout-ms '0'"),
        (["send-setpoint", "--iface", "vcan0", "ten"], "'ten' is not a number"),
        (["send-setpoint", "--iface", "vcan0", "-1"], "outside 0..30 cm"),
        (["send-setpoint", "--iface", "vcan0", "nan"], "is not a number"),
        (["send-setpoint", "--iface", "vcan0", "--counter", "15", "10"], "allowed 0..14"),
        (["send-setpoint", "--iface", "vcan0", "--counter", "-1", "10"], "--counter '-1': allowed 0..14"),
        (["send-setpoint", "-2.5", "--iface", "vcan0"], "setpoint -2.5 cm is outside 0..30 cm"),
        (["send-setpoint", "10"], "need --iface NAME"),
        (["send-reset"], "tank-bus send-reset: need --iface NAME"),
        (["send-reset", "--iface", "vcan0", "now"], "tank-bus send-reset: need --iface NAME"),
        (["send-reset", "--iface", "vcan0", "--counter", "15"], "tank-bus send-reset: --counter '15': allowed 0..14"),
        (["send-algorithm", "--iface", "vcan0"], "need --iface NAME and one algorithm (pid or fuzzy)"),
        (["send-algorithm", "--iface", "vcan0", "lqr"], "unknown algorithm 'lqr'; allowed: pid, fuzzy"),
        (["encode", "LEVEL3"], "unknown frame 'LEVEL3'"),
        (["encode", "LEVEL1", "depth=3"], "no key 'depth' in LEVEL1"),
        (["encode", "LEVEL1", "level"], "expected KEY=VALUE"),
        (["encode", "SYNC", "counter=256"], "counter=256: expected a whole number 0..255"),
        (["encode", "PUMP_CMD", "flow=abc"], "flow=abc: expected a number"),
    ],
)
def test_usage_errors(tank_bus: Path, args: list[str], message: str) -> None:
    res = _run(tank_bus, *args)
    assert res.returncode == 2, res
    assert message in res.stderr


def test_missing_log_file(tank_bus: Path, tmp_path: Path) -> None:
    res = _run(tank_bus, "decode", "--log", str(tmp_path / "none.log"))
    assert res.returncode == 1
    assert "cannot open log" in res.stderr


def test_log_from_stdin_with_bad_lines(tank_bus: Path) -> None:
    level = _run(tank_bus, "encode", "LEVEL1", "level=7").stdout.strip()
    log = "\n".join(
        [
            f"(1734148800.000000) vcan0 {level}",
            "this is not candump",
            "(1734148800.001000) vcan0 110##0011",
            "(1734148800.002000) vcan0 20000004#0020000000000000",
            "",
        ]
    )
    res = _run(tank_bus, "decode", "--log", "-", stdin=log)
    assert res.returncode == 0
    lines = res.stdout.splitlines()
    assert "level=7.000 cm" in lines[0] and lines[0].endswith("E2E=INITIAL")
    assert lines[1] == "-:2: not a candump -l line (timestamp: expected (SECONDS.MICROSECONDS))"
    assert lines[2] == "-:3: CAN FD frame skipped (the rig uses classic CAN)"
    assert lines[3] == "1734148800.002000 ERROR-FRAME error-passive"


def test_count_stops_early(tank_bus: Path) -> None:
    frames = _run(tank_bus, "encode", "SYNC", "counter=1", "--repeat", "5").stdout.split()
    log = "\n".join(f"(1.{i:06d}) vcan0 {f}" for i, f in enumerate(frames)) + "\n"
    res = _run(tank_bus, "decode", "--log", "-", "--count", "2", stdin=log)
    assert res.returncode == 0
    assert len(res.stdout.splitlines()) == 2
