"""tank-sil and ``hil run --sil`` on the host (no bus): SIL equals the recorded HIL runs, is deterministic, and
refuses what it cannot do with a clear error."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from types import ModuleType

import pytest

from .conftest import HIL, REPO, hil_run


@pytest.fixture(scope="module")
def sil_exe(build_dir: Path) -> Path:
    exe = build_dir / "bin" / "tank-sil"
    assert exe.is_file(), f"{exe} missing: cmake --build {build_dir}"
    return exe


# The golden manifest holds the fingerprints of the demo's lockstep runs over CAN (tests/golden): a SIL run of
# the same scenario must give the same telemetry.csv, byte for byte except the masked wall-clock column.
@pytest.mark.parametrize(("scenario", "controller"), [("paper_step", "pid"), ("paper_disturbance", "fuzzy")])
def test_sil_equals_golden_hil_run(
    scenario: str, controller: str, golden: ModuleType, build_dir: Path, tmp_path: Path
) -> None:
    hil_run(scenario, tmp_path, build_dir, "--sil", "--controller", controller)
    manifest = json.loads(golden.DEFAULT_MANIFEST.read_text())
    name = f"{scenario}/{controller}"
    got = golden.fingerprint(tmp_path / "telemetry.csv")
    assert golden.compare(name, manifest["runs"][name], got) == []


def test_outputs_of_a_sil_run(build_dir: Path, tmp_path: Path) -> None:
    hil_run("paper_step", tmp_path, build_dir, "--sil", "--duration", "12")
    for name in ("telemetry.csv", "metrics.json", "report.md", "overview.png", "step_1.png", "run.lcmlog", "bus.log"):
        assert (tmp_path / name).is_file(), name
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["run"]["sil"] is True
    assert metrics["log"]["truth_join"] == "utime"
    assert metrics["states"]["missing_periods"] == 0
    assert len((tmp_path / "telemetry.csv").read_text().splitlines()) == 1 + 1200
    # bus.log is candump -L: the plant's boot-up heartbeats, then the controller's first period.
    first = (tmp_path / "bus.log").read_text().splitlines()[0]
    assert first.startswith("(0.000000) sil0 ")


def test_no_plots_writes_the_same_metrics_without_pngs(build_dir: Path, tmp_path: Path) -> None:
    hil_run("paper_step", tmp_path / "with", build_dir, "--sil", "--duration", "12")
    hil_run("paper_step", tmp_path / "without", build_dir, "--sil", "--duration", "12", "--no-plots")
    assert not list((tmp_path / "without").glob("*.png"))
    with_m = json.loads((tmp_path / "with" / "metrics.json").read_text())
    without_m = json.loads((tmp_path / "without" / "metrics.json").read_text())
    assert with_m["plots"] == ["overview.png", "step_1.png"] and without_m["plots"] == []
    assert with_m["steps"] == without_m["steps"] and with_m["states"] == without_m["states"]
    assert "overview.png" not in (tmp_path / "without" / "report.md").read_text()


def test_sil_is_deterministic(golden: ModuleType, build_dir: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        hil_run("sensor_fault", out, build_dir, "--sil", "--controller", "fuzzy")
    assert golden.fingerprint(a / "telemetry.csv") == golden.fingerprint(b / "telemetry.csv")


def test_kill_plant_goes_safe(build_dir: Path, tmp_path: Path) -> None:
    hil_run("plant_loss", tmp_path, build_dir, "--sil")
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    states = [x["state"] for x in metrics["states"]["transitions"]]
    assert states[-1] == "SAFE"
    safe_t = metrics["states"]["first_safe_t"]
    assert 10.0 < safe_t < 10.5
    # run.die at 10 s: the plant never answers the SYNC of 9.99 s nor any later one, 201 periods to 12 s,
    # each one a lockstep timeout (the 8-bit SYNC echo no longer completes a period after it wraps).
    assert "lockstep timeouts 201," in (tmp_path / "sil.log").read_text()


def test_realtime_scenario_is_refused(build_dir: Path, tmp_path: Path) -> None:
    cmd = [str(HIL), "run", "paper_step", "--sil", "--time", "realtime", "--out", str(tmp_path)]
    r = subprocess.run(cmd + ["--build-dir", str(build_dir)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "time.mode = realtime: SIL runs in lockstep only" in r.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--bogus"], "unknown option '--bogus'"),
        (["--duration"], "option '--duration' needs a value"),
        (["--duration", "1", "--controller-set", "pid.kp=abc"], "pid.kp"),
        (["--duration", "1", "--plant-set", "model.type=cubic"], "model.type"),
        (["--duration", "1", "--time", "realtime"], "SIL runs in lockstep only"),
        (["--duration", "1", "--plant-set", "time.mode=scaled"], "time.mode of the plant is not lockstep"),
        ([], "give --duration S > 0"),
        (["--duration", "1", "--kill-plant", "soon"], "--kill-plant 'soon': expected T_S"),
        (["--duration", "1", "--command-setpoint", "5"], "expected T_S:CM"),
        (["--duration", "1", "--controller-events", "/nonexistent/x.events"], "/nonexistent/x.events"),
        (["--duration", "1", "extra"], "unexpected argument 'extra'"),
    ],
)
def test_bad_usage_exits_2_with_a_clear_message(sil_exe: Path, args: list[str], message: str) -> None:
    r = subprocess.run([str(sil_exe), *args], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr


def test_help(sil_exe: Path) -> None:
    r = subprocess.run([str(sil_exe), "--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0
    assert "--controller-config" in r.stdout and "--plant-set" in r.stdout and "--lcm-log" in r.stdout


def test_translation_uses_the_process_command_lines() -> None:
    """Every option hil run gives either process has a tank-sil meaning (a new one fails here, not in a run)."""
    from hiltools import scenario, sil

    for path in scenario.shipped():
        s = scenario.load(str(path))
        if sil.unsupported(s):
            continue
        events = {"plant": Path("p.events"), "controller": Path("c.events")}
        cmd = sil.command(Path("tank-sil"), s, Path("out"), events)
        assert "--iface" not in cmd and "--lcm-url" not in cmd and "--time" not in cmd
        assert cmd[cmd.index("--duration") + 1] == repr(s.duration_s)
    assert REPO.is_dir()
