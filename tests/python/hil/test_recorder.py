"""tank-record, the recorder of `hil run`: the runner's side on the host (following the log it writes, its summary,
when it is used), and on vcan0 the recorder itself against what it replaces (candump -L, an LCM logger)."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import lcm
import pytest

from hiltools import lcmtypes, runner
from hiltools.lcmtypes import CH_STATUS, CH_TRUTH


def _status(types: object, utime: int) -> bytes:
    msg = types.controller_status_t()  # type: ignore[attr-defined]
    msg.utime = utime
    msg.h2_cm = 9.0 + utime * 1e-6
    return bytes(msg.encode())


def test_follower_counts_messages_and_keeps_the_last_status(tmp_path: Path, build_dir: Path) -> None:
    types = lcmtypes.load_types(build_dir)
    full = tmp_path / "full.lcmlog"
    log = lcm.EventLog(str(full), "w", overwrite=True)
    for k in range(5):
        log.write_event(1000 + k, CH_TRUTH, b"truth")
        log.write_event(1000 + k, CH_STATUS, _status(types, k * 10000))
    log.write_event(2000, CH_STATUS, b"another type on the channel")
    log.close()
    data = full.read_bytes()
    grown = tmp_path / "run.lcmlog"
    follower = runner._LogFollower(grown, types)
    follower.poll()  # no file yet: nothing
    assert follower.messages == 0 and follower.last_status is None
    # The recorder flushes whole batches, but a read may still end inside an event: it waits for the rest.
    cut = len(data) // 2 + 7
    grown.write_bytes(data[:cut])
    follower.poll()
    seen = follower.messages
    assert 0 < seen < 11
    with grown.open("ab") as f:
        f.write(data[cut:])
    follower.poll()
    assert follower.messages == 11
    assert follower.status_count == 5  # the foreign payload does not count as a status
    assert follower.last_utime == 40000
    assert abs(follower.last_status.h2_cm - 9.04) < 1e-12


def test_summary_line_is_parsed() -> None:
    text = "tank-record: reading LCM failed: x\ntank-record: summary can_frames=70009 lcm_messages=20204 can_dropped=0 "
    text += "lcm_dropped=2 lcm_unrecorded=0\n"
    assert runner._recorder_summary(text) == {
        "can_frames": 70009,
        "lcm_messages": 20204,
        "can_dropped": 0,
        "lcm_dropped": 2,
        "lcm_unrecorded": 0,
    }
    assert runner._recorder_summary("killed\n") == {}


def test_recorder_choice(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    url = "udpm://239.255.76.67:7667?ttl=0"
    assert not runner.use_c_recorder(tmp_path, url)  # an older build tree without tank-record
    exe = tmp_path / "bin" / "tank-record"
    exe.parent.mkdir()
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    monkeypatch.delenv(runner.RECORDER_ENV, raising=False)
    assert runner.use_c_recorder(tmp_path, url)
    assert not runner.use_c_recorder(tmp_path, "memq://")
    monkeypatch.setenv(runner.RECORDER_ENV, "python")
    assert not runner.use_c_recorder(tmp_path, url)


@pytest.mark.vcan
def test_tank_record_writes_what_candump_and_an_lcm_logger_write(tmp_path: Path, build_dir: Path) -> None:
    if shutil.which("candump") is None or shutil.which("cansend") is None:
        pytest.skip("can-utils (candump, cansend) not installed")
    url = "udpm://239.255.76.67:40771?ttl=0"
    candump_log = (tmp_path / "candump.log").open("wb")
    candump = subprocess.Popen(["candump", "-L", "vcan0"], stdout=candump_log)
    rec = runner._start_c_recorder(build_dir, "vcan0", url, tmp_path)
    try:
        time.sleep(0.3)  # candump has no ready signal
        frames = ["123#DEADBEEF", "7FF#", "1ABCDEF0#11", "123#R", "080#C4", "110#9807904000000000"]
        for frame in frames * 20:
            subprocess.run(["cansend", "vcan0", frame], check=True)
        lc = lcm.LCM(url)
        payloads = [bytes(range(k % 200)) * 3 for k in range(300)]
        for k, payload in enumerate(payloads):
            lc.publish(f"CH_{k % 3}", payload)
        lc.publish("BIG", b"x" * 30000)
        time.sleep(0.5)
    finally:
        summary = runner._stop_c_recorder(rec, 3.0)
        candump.terminate()
        candump.wait()
        candump_log.close()
    assert rec.exit_status == 0
    assert summary["can_frames"] == len(frames) * 20 and summary["lcm_messages"] == 301
    assert summary["can_dropped"] == 0 and summary["lcm_dropped"] == 0 and summary["lcm_unrecorded"] == 0
    # The same kernel receive times: the two logs are byte for byte the same.
    assert (tmp_path / "bus.log").read_bytes() == (tmp_path / "candump.log").read_bytes()
    events = list(lcm.EventLog(str(tmp_path / "run.lcmlog"), "r"))
    assert [e.eventnum for e in events] == list(range(301))
    assert [(e.channel, e.data) for e in events[:300]] == [(f"CH_{k % 3}", p) for k, p in enumerate(payloads)]
    assert events[300].channel == "BIG" and len(events[300].data) == 30000
    stamps = [e.timestamp for e in events]
    assert stamps == sorted(stamps) and abs(stamps[-1] / 1e6 - time.time()) < 60


def test_log_parser_matches_lcms_reader_and_resyncs(tmp_path: Path) -> None:
    from hiltools import telemetry

    path = tmp_path / "x.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(50):
        log.write_event(1000 + k, f"CH{k % 4}", bytes([k]) * k)
    log.close()
    data = path.read_bytes()
    want = [(e.timestamp, e.channel, e.data) for e in lcm.EventLog(str(path), "r")]
    events, pos = telemetry.parse_events(data)
    assert events == want and pos == len(data)
    # Garbage between events is skipped up to the next sync word; a cut event waits for its rest.
    cut = data.index(b"\xed\xa1\xda\x01", data.index(b"CH3"))  # where event 4 starts
    events, pos = telemetry.parse_events(data[:cut] + b"\x00\x01garbage\xed" + data[cut:])
    assert events == want and pos == len(data) + 10
    events, pos = telemetry.parse_events(data[: len(data) - 5])
    assert events == want[:-1] and data[pos:].startswith(b"\xed\xa1\xda\x01")
