"""tank-bus on vcan0 (CTest label "vcan"; run inside scripts/vcan-sandbox): live decode shows the E2E verdict of
each frame, send-setpoint, send-reset and send-algorithm put protected frames on the bus, bad input is refused
with a clear message."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

BUILD = Path(os.environ.get("TANK_BUILD_DIR", Path(__file__).resolve().parents[3] / "build"))
TANK_BUS = BUILD / "bin" / "tank-bus"
IFACE = "vcan0"


@pytest.fixture(autouse=True)
def _need_bus() -> None:
    if not TANK_BUS.exists():
        pytest.fail(f"{TANK_BUS} missing: build first or set TANK_BUILD_DIR")
    if not Path(f"/sys/class/net/{IFACE}").exists():
        pytest.fail(f"{IFACE} missing: run through scripts/vcan-sandbox")


def _encode(*args: str) -> list[str]:
    return subprocess.run([str(TANK_BUS), "encode", *args], check=True, capture_output=True, text=True).stdout.split()


def _cansend(frame: str) -> None:
    subprocess.run(["cansend", IFACE, frame], check=True)


def test_live_decode_shows_e2e_verdicts() -> None:
    levels = _encode("LEVEL2", "level=9.5", "--repeat", "4")
    bad_id, bad_data = levels[3].split("#")
    corrupted = f"{bad_id}#{int(bad_data[:2], 16) ^ 0x5A:02X}{bad_data[2:]}"
    decoder = subprocess.Popen(
        [str(TANK_BUS), "decode", "--iface", IFACE, "--count", "6", "--duration", "10", "--timeout-ms", "5000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.5)
    _cansend(levels[0])  # INITIAL
    _cansend(levels[1])  # OK
    _cansend(levels[1])  # REPEATED
    _cansend(corrupted)  # CRC_ERROR
    _cansend(levels[3])  # counter 3 after 1: WRONG_SEQUENCE (one lost)
    subprocess.run([str(TANK_BUS), "send-setpoint", "--iface", IFACE, "11.25"], check=True, capture_output=True)
    out, err = decoder.communicate(timeout=15)
    assert decoder.returncode == 0, err
    lines = out.splitlines()
    assert len(lines) == 6, out
    verdicts = [line.rsplit("E2E=", 1)[1] for line in lines]
    assert verdicts == ["INITIAL", "OK", "REPEATED", "CRC_ERROR", "WRONG_SEQUENCE", "INITIAL"], out
    assert "0x111 LEVEL2" in lines[0] and "level=9.500 cm" in lines[0]
    assert "BAD: E2E CRC mismatch" in lines[3]
    assert "0x150 SETPOINT_CMD" in lines[5] and "h2=11.25 cm" in lines[5]
    now = time.time()
    stamp = float(lines[0].split()[0])
    assert abs(now - stamp) < 30, f"kernel timestamp {stamp} far from now {now}"
    assert "0x111 LEVEL2" in err  # per-stream summary on stderr


def test_send_reset_and_algorithm_put_ctrl_cmd_frames_on_the_bus() -> None:
    decoder = subprocess.Popen(
        [str(TANK_BUS), "decode", "--iface", IFACE, "--count", "3", "--duration", "10"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.5)
    sent_at = []
    for args in (
        ["send-reset"],
        ["send-algorithm", "fuzzy", "--counter", "1"],
        ["send-algorithm", "pid", "--counter", "1"],
    ):
        res = subprocess.run([str(TANK_BUS), *args, "--iface", IFACE], check=True, capture_output=True, text=True)
        sent_at.append(time.monotonic())
        assert res.stdout.startswith("sent CTRL_CMD command="), res.stdout
    out, err = decoder.communicate(timeout=15)
    assert decoder.returncode == 0, err
    lines = out.splitlines()
    assert len(lines) == 3, out
    assert "0x151 CTRL_CMD" in lines[0] and "cnt=0" in lines[0] and "command=RESET" in lines[0], out

    # The decoder starts a new sequence after 0.5 s of silence (as the controller does): within it a new
    # sender's counter 1 follows 0 (OK), and reusing counter 1 is a duplicate (REPEATED).
    def expected(gap_s: float, within: str) -> str:
        return within if gap_s < 0.45 else "INITIAL"

    assert "command=SET_ALGORITHM algorithm=FUZZY_PID" in lines[1], out
    assert lines[1].endswith("E2E=" + expected(sent_at[1] - sent_at[0], "OK")), (out, sent_at)
    assert "algorithm=PID" in lines[2], out
    assert lines[2].endswith("E2E=" + expected(sent_at[2] - sent_at[1], "REPEATED")), (out, sent_at)


def test_send_setpoint_rejects_out_of_range() -> None:
    res = subprocess.run([str(TANK_BUS), "send-setpoint", "--iface", IFACE, "31"], capture_output=True, text=True)
    assert res.returncode == 2
    assert "outside 0..30 cm" in res.stderr and "nothing sent" in res.stderr


def test_send_setpoint_unknown_interface() -> None:
    res = subprocess.run(
        [str(TANK_BUS), "send-setpoint", "--iface", "nosuchcan0", "10"], capture_output=True, text=True
    )
    assert res.returncode == 2
    assert "'nosuchcan0' does not exist" in res.stderr


def test_candump_log_of_live_traffic_decodes() -> None:
    log = subprocess.Popen(
        ["candump", "-l", "-s", "0", IFACE], cwd=str(BUILD), stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    time.sleep(0.3)
    for frame in _encode("PUMP_FB", "flow=95.64", "state=1", "sync_echo=3", "--repeat", "2"):
        _cansend(frame)
    time.sleep(0.3)
    log.terminate()
    log.wait(timeout=5)
    logs = sorted(BUILD.glob("candump-*.log"), key=lambda p: p.stat().st_mtime)
    assert logs, "candump -l wrote no log"
    # Two cansend processes can be more than the stream's 3 cycle times (30 ms) apart on a loaded machine: that
    # is a TIMEOUT by the E2E rules, not what this test is about.
    res = subprocess.run(
        [str(TANK_BUS), "decode", "--log", str(logs[-1]), "--timeout-ms", "5000"],
        capture_output=True,
        text=True,
        check=True,
    )
    logs[-1].unlink()
    lines = res.stdout.splitlines()
    assert [line.rsplit("E2E=", 1)[1] for line in lines] == ["INITIAL", "OK"]
    assert all("flow=95.64 cm^3/s state=RUNNING" in line for line in lines)
