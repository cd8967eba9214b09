"""`hil run` orchestration with stand-in executables (tests/python/hil/fakes/fake_node.py) on the loopback
interface: no CAN bus needed, so it runs on the host. The real executables are tested in test_e2e_vcan.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from hiltools import runner
from hiltools.scenario import load

from .conftest import REPO

SCEN = """
name = "fake"
description = "runner test"
duration_s = {duration}
[controller]
setpoint_cm = 9.0
[[timeline]]
t = 1.0
setpoint_cm = 12.0
[[timeline]]
t = 2.0
command_setpoint_cm = 25.0
[[timeline]]
t = 2.5
command_setpoint_cm = 11.0
{extra}
"""


def hil_run(
    tmp_path: Path,
    build: Path,
    duration: float = 4.0,
    extra: str = "",
    env: dict | None = None,
    args: tuple[str, ...] = (),
) -> tuple[subprocess.CompletedProcess, Path]:
    scen = tmp_path / "fake.toml"
    scen.write_text(SCEN.format(duration=duration, extra=extra))
    out = tmp_path / "out"
    full_env = dict(os.environ, PYTHONPATH=str(REPO / "scripts"), **(env or {}))
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "run",
            str(scen),
            "--iface",
            "lo",
            "--build-dir",
            str(build),
            "--out",
            str(out),
            "--grace",
            "1",
            *args,
        ],
        capture_output=True,
        text=True,
        env=full_env,
        timeout=120,
    )
    return r, out


def test_run_records_drives_and_analyses(tmp_path: Path, fake_build: Path) -> None:
    r, out = hil_run(tmp_path, fake_build)
    assert r.returncode == 0, r.stderr
    for name in (
        "run.lcmlog",
        "telemetry.csv",
        "metrics.json",
        "report.md",
        "overview.png",
        "plant.log",
        "controller.log",
        "plant.events",
        "controller.events",
    ):
        assert (out / name).exists(), name
    assert "1.0 setpoint.h2 12.0" in (out / "controller.events").read_text()
    m = json.loads((out / "metrics.json").read_text())
    # The events-file step at 1 s, the rejected HMI request (25 cm) leaves no trace, the accepted one (11 cm) does.
    assert [(s["setpoint_from"], s["setpoint_to"]) for s in m["steps"]] == [(9.0, 12.0), (12.0, 11.0)]
    assert m["steps"][1]["t_step"] == pytest.approx(2.5, abs=0.2)
    assert "setpoint 25.0 rejected" in (out / "controller.log").read_text()
    assert m["run"]["problems"] == []
    assert m["periods"] >= 390
    assert "fake: PID" in (out / "report.md").read_text()
    assert "controller time" in r.stderr  # the progress bar


def test_kill_plant_is_the_plants_own_event(tmp_path: Path, fake_build: Path) -> None:
    r, out = hil_run(tmp_path, fake_build, extra="[[timeline]]\nt = 3.0\nkill_plant = true\n")
    assert r.returncode == 0, r.stderr
    assert "3.0 run.die true" in (out / "plant.events").read_text()
    m = json.loads((out / "metrics.json").read_text())
    assert m["run"]["plant_killed_at_s"] == 3.0
    assert "exit status 137" in {p["name"]: p["exit"] for p in m["run"]["processes"]}["tank-plant"]
    assert m["run"]["problems"] == []
    assert m["states"]["first_safe_t"] > 3.0
    assert m["states"]["max_abs_q_cmd_in_safe_cm3s"] == 0.0


def test_plant_that_dies_is_reported_with_status_and_log(tmp_path: Path, fake_build: Path) -> None:
    r, out = hil_run(tmp_path, fake_build, duration=30.0, env={"FAKE_PLANT_EXIT_AFTER": "2.0"})
    assert r.returncode == 1
    assert "tank-plant stopped unexpectedly" in r.stderr
    assert "exit status 3" in r.stderr
    assert "boom (simulated crash)" in r.stderr  # the tail of its log
    assert (out / "telemetry.csv").exists()  # what was recorded is still analysed


def test_stall_is_aborted_with_a_clear_message(tmp_path: Path, fake_build: Path) -> None:
    t0 = time.monotonic()
    r, out = hil_run(
        tmp_path, fake_build, duration=30.0, env={"FAKE_CONTROLLER_HANG_AT": "1.0"}, args=("--stall-timeout", "2")
    )
    assert r.returncode == 1
    assert "no telemetry progress for 2 s of wall time (last controller time 0.99 s)" in r.stderr
    assert time.monotonic() - t0 < 30
    assert (out / "metrics.json").exists()


def test_stop_file_stops_cleanly_and_keeps_the_data(tmp_path: Path, fake_build: Path) -> None:
    scen = tmp_path / "fake.toml"
    scen.write_text(SCEN.format(duration=60.0, extra=""))
    out = tmp_path / "out"
    stop = tmp_path / "stop"
    p = subprocess.Popen(
        [
            str(REPO / "scripts" / "hil"),
            "run",
            str(scen),
            "--iface",
            "lo",
            "--build-dir",
            str(fake_build),
            "--out",
            str(out),
            "--stop-file",
            str(stop),
            "--no-progress",
        ],
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO / "scripts")),
    )
    time.sleep(4.0)
    stop.touch()
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted (stop file" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["run"]["interrupted"] and m["periods"] > 100
    assert {x["name"]: x["exit"] for x in m["run"]["processes"]}["tank-controller"] == "exit status 0"


def test_sigint_stops_both_processes_and_keeps_the_data(tmp_path: Path, fake_build: Path) -> None:
    scen = tmp_path / "fake.toml"
    scen.write_text(SCEN.format(duration=60.0, extra=""))
    out = tmp_path / "out"
    p = subprocess.Popen(
        [
            str(REPO / "scripts" / "hil"),
            "run",
            str(scen),
            "--iface",
            "lo",
            "--build-dir",
            str(fake_build),
            "--out",
            str(out),
            "--no-progress",
        ],
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO / "scripts")),
    )
    time.sleep(4.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted (SIGINT)" in err
    assert (out / "telemetry.csv").exists()
    logs = (out / "plant.log").read_text() + (out / "controller.log").read_text()
    assert "fake plant: SIGTERM, bye" in logs and "fake controller: SIGTERM, bye" in logs


def test_missing_executables_are_named(tmp_path: Path) -> None:
    opts = runner.RunOptions(scenario=load("paper_step"), out_dir=tmp_path / "o", build_dir=tmp_path / "nowhere")
    with pytest.raises(runner.RunError, match="missing executable.*tank-plant.*scripts/setup"):
        runner.run(opts)
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "run", "paper_step", "--iface", "lo", "--build-dir", str(tmp_path / "nowhere")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "missing executable" in r.stderr


def test_commands_follow_the_contract(tmp_path: Path) -> None:
    s = load("plant_loss")
    p = runner.plant_command(Path("/b/tank-plant"), s, "vcan0", "udpm://x", tmp_path / "p.events")
    assert p[:2] == ["/b/tank-plant", "run"]
    for pair in (
        ["--time", "lockstep"],
        ["--model", "nonlinear"],
        ["--h1", "13.6"],
        ["--h2", "9.0"],
        ["--duration", "0"],
        ["--seed", "6"],
        ["--iface", "vcan0"],
        ["--lcm-url", "udpm://x"],
    ):
        assert " ".join(pair) in " ".join(p)
    assert "time.start=first_sync" not in p  # lockstep waits for SYNC anyway
    rt = runner.plant_command(Path("/b/tank-plant"), s.with_overrides(time_mode="realtime"), "vcan0", "u", None)
    assert "--set time.start=first_sync" in " ".join(rt)  # the rig holds its initial state until the first SYNC
    c = runner.controller_command(Path("/b/tank-controller"), s, "vcan0", "udpm://x", None)
    for pair in (
        ["--duration", "12.0"],
        ["--algorithm", "pid"],
        ["--setpoint", "9.0"],
        ["--set", "time.lockstep_timeout=0.03"],
        ["--period", "0.01"],
    ):
        assert " ".join(pair) in " ".join(c)
    assert "--events" not in c
