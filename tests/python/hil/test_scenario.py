"""The scenario parser: every shipped file, and each kind of error naming the file and the field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hiltools import scenario as sc

REPO = Path(__file__).resolve().parents[3]
GOOD = """
name = "t"
description = "test"
duration_s = 30.0
[time]
mode = "lockstep"
[plant]
model = "nonlinear"
[controller]
algorithm = "pid"
setpoint_cm = 9.0
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "x.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", sc.shipped(), ids=lambda p: p.stem)
def test_shipped_scenarios_parse(path: Path) -> None:
    s = sc.load(str(path))
    assert s.name == path.stem
    assert s.duration_s > 0
    assert all(0.0 <= e.t <= s.duration_s for e in s.timeline)
    assert [e.t for e in s.timeline] == sorted(e.t for e in s.timeline)
    assert s.description


def test_the_required_scenarios_are_shipped() -> None:
    names = {p.stem for p in sc.shipped()}
    assert {
        "paper_step",
        "paper_step_linear",
        "paper_disturbance",
        "setpoint_sequence",
        "sensor_fault",
        "plant_loss",
        "overflow_attempt",
    } <= names


def test_load_by_name_and_translation() -> None:
    s = sc.load("paper_disturbance")
    plant = s.events_file_text("plant").splitlines()
    assert plant[1:] == ["10.0 disturbance.qd2 -20.0", "70.0 disturbance.qd2 0.0"]
    assert s.events_for("controller") == []
    assert s.disturbance_times() == [10.0, 70.0]
    assert s.plant_set["level2.noise_std"] == "0.0"


def test_timed_actions_are_process_events() -> None:
    """Defect 8: no action is left to the runner's clock; each is an event of the process that carries it out."""
    s = sc.load("plant_loss")
    (kill,) = s.events_for("plant")
    assert (kill.t, kill.key, kill.value) == (10.0, "run.die", "true")
    assert s.controller_set == {"time.lockstep_timeout": "0.03"}
    o = sc.load("overflow_attempt")
    assert [(e.key, e.value) for e in o.events_for("controller")] == [
        ("setpoint.h2", "17.0"),
        ("hmi.setpoint", "25.0"),
        ("hmi.setpoint", "19.0"),
    ]
    assert not [e for e in s.timeline + o.timeline if e.process not in ("plant", "controller")]


def test_new_fault_fields_and_bus_fault(tmp_path: Path) -> None:
    p = tmp_path / "f.toml"
    p.write_text(
        GOOD
        + "[[timeline]]\nt = 2\nlevel2_fault = 'fail_low'\nleak1 = 3.5\nframe_loss = 0.1\npump_fault = 'runaway'\n"
        + "pump_fault_magnitude = 40\nstall_controller_s = 2\nplant_events = { 'switch1.fault' = 'tripped' }\n"
        + "[[timeline]]\nt = 3\nbus_fault = 'forge'\nbus_fault_duration_s = 4\nbus_fault_value_cm = 0\n"
        + "[expect]\nreaction = 'SAFE'\nbits = ['LEVEL2_TIMEOUT']\ndetect_within_s = 2\nmax_h1_cm = 28.5\n"
    )
    s = sc.load(str(p))
    assert s.events_file_text("plant").splitlines()[1:] == [
        "2.0 level2.fault fail_low",
        "2.0 pump.fault runaway",
        "2.0 pump.fault_magnitude 40.0",
        "2.0 leak.a1 3.5",
        "2.0 bus.loss 0.1",
        "2.0 switch1.fault tripped",
    ]
    assert s.events_file_text("controller").splitlines()[1:] == ["2.0 inject.stall 2.0"]
    assert s.injection is not None
    assert s.injection.args(0.01) == ["--fault", "forge", "--at", "3.0", "--duration", "4.0", "--period", "0.01"] + [
        "--value",
        "0.0",
    ]
    assert s.fault_times() == [2.0, 3.0]
    assert s.expect is not None and s.expect.reaction == "SAFE" and s.expect.bits == ("LEVEL2_TIMEOUT",)
    assert s.expect.max_h2_cm is None


def test_overrides() -> None:
    s = sc.load("paper_step").with_overrides(algorithm="fuzzy", model="linear", time_mode="scaled", duration_s=5.0)
    assert (s.algorithm, s.model, s.time_mode, s.duration_s) == ("fuzzy", "linear", "scaled", 5.0)
    with pytest.raises(sc.ScenarioError, match="--controller: 'lqr' is not allowed; allowed: pid, fuzzy"):
        s.with_overrides(algorithm="lqr")


def test_timeline_is_sorted_stably(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        GOOD + "[[timeline]]\nt = 20\nqd1 = 5\n[[timeline]]\nt = 10\nsetpoint_cm = 10\n[[timeline]]\nt = 20\nqd1 = 0\n",
    )
    s = sc.load(str(p))
    assert [(e.t, e.key, e.value) for e in s.timeline] == [
        (10.0, "setpoint.h2", "10.0"),
        (20.0, "disturbance.qd1", "5.0"),
        (20.0, "disturbance.qd1", "0.0"),
    ]


BAD = [
    ("duration_s = -1", GOOD.replace("duration_s = 30.0", "duration_s = -1"), "duration_s: must be a number > 0"),
    ("no duration", GOOD.replace("duration_s = 30.0", ""), "duration_s: missing (required)"),
    (
        "bad mode",
        GOOD.replace('mode = "lockstep"', 'mode = "fast"'),
        "time.mode: 'fast' is not allowed; allowed: lockstep, realtime, scaled",
    ),
    (
        "bad model",
        GOOD.replace('model = "nonlinear"', 'model = "quadratic"'),
        "plant.model: 'quadratic' is not allowed",
    ),
    ("bad algorithm", GOOD.replace('algorithm = "pid"', "algorithm = 3"), "controller.algorithm: must be a string"),
    (
        "setpoint over rim",
        GOOD.replace("setpoint_cm = 9.0", "setpoint_cm = 31"),
        "controller.setpoint_cm: must be a number in [0, 30]",
    ),
    ("unknown top field", GOOD + "colour = 1\n", "colour: unknown field"),
    ("unknown plant field", GOOD.replace("[plant]", "[plant]\nvolume = 3"), "plant.volume: unknown field"),
    ("time t negative", GOOD + "[[timeline]]\nt = -1\nsetpoint_cm = 10\n", "timeline[0].t: must be a number >= 0"),
    (
        "time t string",
        GOOD + '[[timeline]]\nt = 1\nsetpoint_cm = 10\n[[timeline]]\nt = 2\nqd1 = 1\n[[timeline]]\nt = "x"\nqd1 = 1\n',
        "timeline[2].t: must be a number >= 0",
    ),
    ("t after end", GOOD + "[[timeline]]\nt = 40\nsetpoint_cm = 10\n", "timeline[0].t: 40 s is after the end"),
    ("no action", GOOD + "[[timeline]]\nt = 4\n", "timeline[0]: no action"),
    ("unknown action", GOOD + "[[timeline]]\nt = 4\nexplode = true\n", "timeline[0].explode: unknown field"),
    (
        "bad fault",
        GOOD + '[[timeline]]\nt = 4\nlevel2_fault = "melted"\n',
        "timeline[0].level2_fault: 'melted' is not allowed; allowed: none, stuck, dropout",
    ),
    ("qd out of range", GOOD + "[[timeline]]\nt = 4\nqd2 = -400\n", "timeline[0].qd2: must be a number in [-300, 300]"),
    ("bool as number", GOOD + "[[timeline]]\nt = 4\nqd2 = true\n", "timeline[0].qd2: must be a number"),
    ("kill not bool", GOOD + "[[timeline]]\nt = 4\nkill_plant = 1\n", "timeline[0].kill_plant: must be true or false"),
    ("set key", GOOD.replace("[plant]", '[plant]\nset = { "Model TC" = 1 }'), 'plant.set."Model TC": key must be'),
    (
        "rise limits",
        GOOD + "[metrics]\nrise_time_limits = [0.9, 0.1]\n",
        "metrics.rise_time_limits: must be [low, high]",
    ),
    ("timeline not array", GOOD.replace('name = "t"', 'name = "t"\ntimeline = 3'), "timeline: must be an array"),
    ("toml syntax", GOOD + "[[timeline]\n", "not valid TOML"),
    (
        "expect reaction",
        GOOD + "[expect]\nreaction = 'panic'\n",
        "expect.reaction: 'panic' is not allowed; allowed: SAFE",
    ),
    ("expect bit", GOOD + "[expect]\nreaction = 'SAFE'\nbits = ['level2']\n", "expect.bits: must be a list of fault"),
    ("expect extra", GOOD + "[expect]\nreaction = 'SAFE'\nwithin = 2\n", "expect.within: unknown field"),
    (
        "two bus faults",
        GOOD + "[[timeline]]\nt = 1\nbus_fault = 'flood'\n[[timeline]]\nt = 2\nbus_fault = 'forge'\n",
        "timeline[1].bus_fault: one bus fault per scenario",
    ),
    ("rate alone", GOOD + "[[timeline]]\nt = 1\nbus_fault_rate_hz = 5\n", "timeline[0].bus_fault_rate_hz: only with"),
    (
        "loss > 1",
        GOOD + "[[timeline]]\nt = 1\nframe_loss = 1.5\n",
        "timeline[0].frame_loss: must be a number in [0, 1]",
    ),
]


@pytest.mark.parametrize("label, text, message", BAD, ids=[b[0] for b in BAD])
def test_malformed_scenarios_name_file_and_field(tmp_path: Path, label: str, text: str, message: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(sc.ScenarioError) as info:
        sc.load(str(p))
    assert str(info.value).startswith(f"{p}: ")
    assert message in str(info.value)


def test_unknown_scenario_name_lists_known() -> None:
    with pytest.raises(sc.ScenarioError, match="known: .*paper_step"):
        sc.resolve("no_such_scenario")


def test_check_command(tmp_path: Path) -> None:
    hil = REPO / "scripts" / "hil"
    ok = subprocess.run([str(hil), "check"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "paper_step.toml: ok" in ok.stdout
    bad = write(tmp_path, GOOD + "[[timeline]]\nt = -1\nsetpoint_cm = 10\n")
    r = subprocess.run([str(hil), "check", str(bad)], capture_output=True, text=True)
    assert r.returncode == 1
    assert f"{bad}: timeline[0].t: must be a number >= 0" in r.stderr


def test_run_reports_a_bad_scenario_with_exit_status_2(tmp_path: Path) -> None:
    bad = write(tmp_path, GOOD.replace('mode = "lockstep"', "mode = 1"))
    r = subprocess.run(
        [sys.executable, "-m", "hiltools", "run", str(bad), "--no-sandbox"],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(REPO / "scripts"), "PATH": "/usr/bin:/bin"},
    )
    assert r.returncode == 2
    assert "time.mode: must be a string" in r.stderr
