"""Realtime end-to-end tests (marker "realtime"): tank-plant and tank-controller with --time realtime, the
production watchdog settings (no scenario changes any supervisor or timeout key) and no retries.

They need vcan0 and two CPUs: scripts/test runs them in scripts/vcan-sandbox --kernel qemu (the realtime lane,
docs/sandbox.md); natively where vcan0 exists they run as they are. Elsewhere (no vcan0, or UML's single CPU,
where a realtime loop trips its watchdogs) they are skipped, unless TANK_REALTIME_REQUIRED=1 (scripts/test sets
it) turns the skip into a failure.

Wall-clock checks use the kernel timestamps of the bus log (candump -L, as `hil run` records it), not the
controller's own clock. The lockstep reference of the paper_step comparison comes from TANK_RT_LOCKSTEP_DIR
(runs `paper_step-pid`, `paper_step-fuzzy` of the same duration, made by scripts/test in the fast UML sandbox), or
is run here when that is not set.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hiltools import campaign, lcmtypes, runner
from hiltools.scenario import load
from hiltools.telemetry import parse_events, read_csv

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "bench" / "loop_timing"))
import loop_timing  # noqa: E402  (bench/loop_timing: the bus log reader, found through the path above)

pytestmark = pytest.mark.realtime

PERIOD_S = 0.01
# Realtime paper_step against the lockstep run of the same scenario (issue 14).
OVERSHOOT_TOLERANCE_PP = 1.0
SETTLING_TOLERANCE_S = 2.0
# Both controllers settle within 21 s of the step at t = 10 s (docs/experiments.md); the rest is margin.
PAPER_STEP_DURATION_S = 40.0
# The slowest controller watchdog that a lost plant trips (heartbeats, supervisor.heartbeat_timeout = 0.35 s)
# plus two periods, as in the lockstep tests (tests/python/hil/test_e2e_vcan.py); here in wall-clock time.
WATCHDOG_MAX_S = 0.35 + 2 * PERIOD_S
# A silent LEVEL2 trips supervisor.level_timeout (0.1 s), checked once per period; the third period is the
# emulator's: under TCG a period starts up to ~10 ms late (p99.9 of the period jitter on an idle machine), and
# on an idle run here SAFE came 103-112 ms after the last frame.
LEVEL_WATCHDOG_MAX_S = 0.1 + 3 * PERIOD_S
STATE_SAFE = 3
STATE_RUN = 2
# CAN IDs (protocol/tank_rig.dbc) of the frames the plant process sends: levels, pump feedback, switch states,
# heartbeats, EMCY.
PLANT_IDS = {0x110, 0x111, 0x120, 0x702, 0x703, 0x704, 0x082, 0x083, 0x084, 0x090, 0x706, 0x086}
CTRL_STATUS_ID = 0x180
EMCY_PUMP_ID = 0x082
PUMP_CMD_ID = 0x100
LEVEL2_ID = 0x111
LCM_BUFFER_WARNING = "receive buffer size"
# The drive's own command watchdog (pump.watchdog, docs/config-plant.md) and what a stalled controller leaves.
DRIVE_WATCHDOG_S = 0.5
STALL_S = 3.0


def ctrl_state(frame: loop_timing.Frame) -> int:
    return frame.data[0]  # CTRL_STATUS State: bits 0..7


def pump_cmd(frame: loop_timing.Frame) -> tuple[float, bool]:
    """FlowCmd (cm^3/s) and Enable of a PUMP_CMD frame (DBC: Enable bit 12, FlowCmd bits 16..31, 0.01)."""
    return int.from_bytes(frame.data[2:4], "little") * 0.01, bool(frame.data[1] & 0x10)


@pytest.fixture(scope="module", autouse=True)
def realtime_capable() -> None:
    why = None
    if not Path("/sys/class/net/vcan0").exists():
        why = "needs vcan0: run through scripts/vcan-sandbox --kernel qemu (scripts/test does), or natively"
    elif (os.cpu_count() or 1) < 2:
        why = "needs two CPUs: the UML sandbox has one; use scripts/vcan-sandbox --kernel qemu"
    if why is None:
        return
    if os.environ.get("TANK_REALTIME_REQUIRED") == "1":
        pytest.fail(f"TANK_REALTIME_REQUIRED=1, but this is no place for the realtime lane: {why}")
    pytest.skip(why)


@pytest.fixture(scope="module")
def out_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    keep = os.environ.get("TANK_E2E_OUT")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        return Path(keep)
    return tmp_path_factory.mktemp("realtime")


def run_scenario(
    name: str, controller: str, time_mode: str, duration_s: float, out: Path, build_dir: Path
) -> dict[str, Any]:
    """One run through hiltools' runner in this process (its imports are paid once, which counts under TCG),
    without plots (matplotlib under TCG costs more than the run's analysis); returns metrics.json."""
    s = load(name).with_overrides(algorithm=controller, time_mode=time_mode, duration_s=duration_s)
    opts = runner.RunOptions(scenario=s, out_dir=out, build_dir=build_dir, progress=False, plots=False)
    rc = runner.run(opts)
    metrics = json.loads((out / "metrics.json").read_text())
    assert rc == 0, f"hil run {name} --controller {controller} --time {time_mode} failed: {metrics['run']['problems']}"
    return metrics


def no_lcm_warning(out: Path) -> None:
    for log in ("controller.log", "plant.log"):
        text = (out / log).read_text(errors="replace")
        assert LCM_BUFFER_WARNING not in text, f"{out / log}: LCM warns about its receive buffer:\n{text[:2000]}"


def lockstep_reference(controller: str, out_root: Path, build_dir: Path) -> dict[str, Any]:
    given = os.environ.get("TANK_RT_LOCKSTEP_DIR")
    if given:
        m = json.loads((Path(given) / f"paper_step-{controller}" / "metrics.json").read_text())
    else:
        m = run_scenario(
            "paper_step",
            controller,
            "lockstep",
            PAPER_STEP_DURATION_S,
            out_root / f"paper_step-{controller}-lockstep",
            build_dir,
        )
    assert m["run"]["time_mode"] == "lockstep", "the reference must be a lockstep run"
    assert m["steps"][0]["t_end"] == pytest.approx(PAPER_STEP_DURATION_S - PERIOD_S, abs=0.05), (
        "the reference must have the same duration"
    )
    return m


def step_summary(m: dict[str, Any]) -> str:
    (step,) = m["steps"]
    settling = step["settling_time_s"]
    return (
        f"overshoot {step['overshoot_pct']:.2f} %, settling "
        f"{'none' if settling is None else f'{settling:.2f} s'}, first SAFE {m['states']['first_safe_t']}"
    )


@pytest.mark.parametrize("controller", ["pid", "fuzzy"])
def test_realtime_paper_step_matches_lockstep(controller: str, out_root: Path, build_dir: Path) -> None:
    """`scripts/hil run paper_step --time realtime` as a user types it (it must work out of the box: no LCM
    warning, no SAFE trip, in real time), against the lockstep run of the same scenario."""
    ref = lockstep_reference(controller, out_root, build_dir)
    out = out_root / f"paper_step-{controller}-realtime"
    start = time.monotonic()
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "run",
            "paper_step",
            "--controller",
            controller,
            "--time",
            "realtime",
            "--duration",
            repr(PAPER_STEP_DURATION_S),
            "--out",
            str(out),
            "--build-dir",
            str(build_dir),
            "--no-progress",
            # The PID run draws its plots as a user's run does; the fuzzy one saves their ~20 s under TCG.
            *(["--no-plots"] if controller == "fuzzy" else []),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        stdin=subprocess.DEVNULL,
        check=False,
    )
    wall_s = time.monotonic() - start
    assert (out / "metrics.json").exists(), r.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    print(f"{controller}: realtime {step_summary(m)}; lockstep {step_summary(ref)}")
    assert LCM_BUFFER_WARNING not in r.stderr, r.stderr[-3000:]
    no_lcm_warning(out)
    assert m["run"]["time_mode"] == "realtime" and wall_s >= PAPER_STEP_DURATION_S
    assert m["states"]["first_safe_t"] is None, f"SAFE trip in realtime: {m['states']}"
    assert r.returncode == 0, r.stderr[-3000:]
    assert m["states"]["final_state"] == "RUN"
    (rt,) = m["steps"]
    (ls,) = ref["steps"]
    assert rt["settled"] and ls["settled"], (rt, ls)
    assert abs(rt["overshoot_pct"] - ls["overshoot_pct"]) <= OVERSHOOT_TOLERANCE_PP, (rt, ls)
    assert abs(rt["settling_time_s"] - ls["settling_time_s"]) <= SETTLING_TOLERANCE_S, (rt, ls)


def test_realtime_plant_loss_is_safe_within_the_watchdog(out_root: Path, build_dir: Path) -> None:
    out = out_root / "plant_loss-realtime"
    m = run_scenario("plant_loss", "pid", "realtime", 12.0, out, build_dir)
    frames = loop_timing.read_bus_log(out / "bus.log")
    t_gone = max(f.t_s for f in frames if f.can_id in PLANT_IDS)
    after = [f for f in frames if f.t_s > t_gone]
    safe = [f for f in after if f.can_id == CTRL_STATUS_ID and ctrl_state(f) == STATE_SAFE]
    assert safe, "no CTRL_STATUS with State SAFE after the plant's last frame"
    t_safe = safe[0].t_s
    before = [f for f in frames if f.can_id == CTRL_STATUS_ID and f.t_s < t_gone]
    assert before and ctrl_state(before[-1]) == STATE_RUN, "the controller must run until the plant is gone"
    print(f"plant loss: SAFE {1000 * (t_safe - t_gone):.1f} ms after the plant's last frame (wall clock)")
    assert t_safe - t_gone <= WATCHDOG_MAX_S
    commands = [pump_cmd(f) for f in after if f.can_id == PUMP_CMD_ID and f.t_s >= t_safe]
    assert commands, "no PUMP_CMD after SAFE"
    assert all(flow == 0.0 and not enable for flow, enable in commands), "the pump command must be 0, disabled"
    # The PUMP_CMD of the period that went SAFE precedes its CTRL_STATUS: it is already 0.
    last_before_safe = [pump_cmd(f) for f in after if f.can_id == PUMP_CMD_ID and f.t_s < t_safe]
    assert not last_before_safe or last_before_safe[-1] == (0.0, False)
    assert m["states"]["safe_cause"] != 0
    cols = read_csv(out / "telemetry.csv")
    assert np.all(cols["q_cmd"][cols["t"] >= m["states"]["first_safe_t"]] == 0.0)


def test_realtime_sensor_dropout_trips_the_level_watchdog(out_root: Path, build_dir: Path) -> None:
    out = out_root / "sensor_fault-realtime"
    m = run_scenario("sensor_fault", "pid", "realtime", 12.0, out, build_dir)
    frames = loop_timing.read_bus_log(out / "bus.log")
    t_last = max(f.t_s for f in frames if f.can_id == LEVEL2_ID)
    safe = [f for f in frames if f.can_id == CTRL_STATUS_ID and ctrl_state(f) == STATE_SAFE]
    assert safe, "no CTRL_STATUS with State SAFE"
    # The bus, not the telemetry, tells whether the controller was running normally until the dropout.
    before = [f for f in frames if f.can_id == CTRL_STATUS_ID and f.t_s <= t_last]
    assert before and ctrl_state(before[-1]) == STATE_RUN, "the controller must run until the dropout"
    print(f"LEVEL2 dropout: SAFE {1000 * (safe[0].t_s - t_last):.1f} ms after the last LEVEL2 frame (wall clock)")
    assert t_last < safe[0].t_s <= t_last + LEVEL_WATCHDOG_MAX_S, "SAFE must follow the dropout within the watchdog"
    assert m["states"]["safe_cause"] == 0x2, f"the LEVEL2 timeout must be the cause: {m['states']}"
    commands = [pump_cmd(f) for f in frames if f.can_id == PUMP_CMD_ID and f.t_s > safe[0].t_s]
    assert commands and all(c == (0.0, False) for c in commands)


def test_realtime_controller_stall_is_caught_by_the_drive_and_then_the_controller(
    out_root: Path, build_dir: Path
) -> None:
    """The campaign's controller_stalled row (tank-controller stops for 3 s of wall clock at 5 s), in realtime
    as it is meant: the row meets its bounds (STALL, SAFE, pump off, levels), and on the bus and in the plant's
    truth the drive stopped the pump on its own within its watchdog while the controller was silent."""
    (s,) = [c for c in campaign.catalogue() if c.name == "controller_stalled"]
    assert s.time_mode == "realtime"
    out = out_root / "controller_stalled-realtime"
    rc = runner.run(runner.RunOptions(scenario=s, out_dir=out, build_dir=build_dir, progress=False, plots=False))
    assert rc == 0, (out / "controller.log").read_text(errors="replace")[-2000:]
    no_lcm_warning(out)
    row = campaign.evaluate_run(s, out)
    assert row.meets, "; ".join(row.failures)

    frames = loop_timing.read_bus_log(out / "bus.log")
    commands = [f for f in frames if f.can_id == PUMP_CMD_ID]
    gap_s, last_cmd, first_after = max(((b.t_s - a.t_s, a, b) for a, b in pairwise(commands)), key=lambda g: g[0])
    print(f"controller stall: no PUMP_CMD for {gap_s:.3f} s of wall clock")
    assert STALL_S - 0.1 <= gap_s <= STALL_S + 0.5, "the stall must show as one gap of about 3 s on the bus"
    # The drive announces its watchdog trip with EMCY_PUMP (kernel timestamps, the plant's own clock).
    emcy = [f for f in frames if f.can_id == EMCY_PUMP_ID and last_cmd.t_s < f.t_s < first_after.t_s]
    assert emcy, "no EMCY_PUMP while the controller was stalled: the drive did not stop on its own"
    delay_s = emcy[0].t_s - last_cmd.t_s
    print(f"controller stall: the drive stopped {1000 * delay_s:.1f} ms after the last PUMP_CMD (watchdog 0.5 s)")
    assert DRIVE_WATCHDOG_S - 2 * PERIOD_S <= delay_s <= DRIVE_WATCHDOG_S + 5 * PERIOD_S

    # The plant's truth: from the trip to the controller's return, the drive follows a command of 0.
    types = lcmtypes.load_types(build_dir)
    events, _ = parse_events((out / "run.lcmlog").read_bytes())
    truth = [types.plant_truth_t.decode(data) for _, ch, data in events if ch == lcmtypes.CH_TRUTH]
    held = [m for m in truth if m.pump_watchdog_tripped]
    assert held and all(m.q_cmd_cm3s == 0.0 for m in held), "a tripped drive must follow a command of 0"


def sched_policy(pid: int) -> tuple[int, int]:
    """(policy, rt_priority) from /proc/PID/stat (fields 41 and 40)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[38]), int(fields[37])


def vm_locked_kib(pid: int) -> int:
    match = re.search(r"^VmLck:\s+(\d+) kB", Path(f"/proc/{pid}/status").read_text(), re.MULTILINE)
    return int(match.group(1)) if match else 0


def test_rt_flag_gives_sched_fifo_and_locked_memory(tmp_path: Path, build_dir: Path) -> None:
    """tank-controller --rt: SCHED_FIFO priority 50 and mlockall, granted (no warning), and a clean realtime run."""
    if os.geteuid() != 0 and resource.getrlimit(resource.RLIMIT_RTPRIO)[0] < 50:
        pytest.skip("--rt needs root or an RLIMIT_RTPRIO of 50 (the QEMU guest runs as root)")
    url = runner.private_lcm_url()
    common = ["--iface", "vcan0", "--lcm-url", url, "--time", "realtime"]
    plant_cmd = [
        str(build_dir / "bin" / "tank-plant"),
        "run",
        *common,
        "--h1",
        "13.6",
        "--h2",
        "9.0",
        "--set",
        "model.qp_init=95.64",
    ]
    ctrl_cmd = [
        str(build_dir / "bin" / "tank-controller"),
        "run",
        *common,
        "--duration",
        "8",
        "--setpoint",
        "9.0",
        "--rt",
    ]
    with (tmp_path / "bus.log").open("wb") as bus_log, (tmp_path / "controller.log").open("wb") as ctrl_log:
        dump = subprocess.Popen(["candump", "-L", "vcan0"], stdout=bus_log, stdin=subprocess.DEVNULL)
        plant = subprocess.Popen(
            plant_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL
        )
        try:
            time.sleep(0.5)
            ctrl = subprocess.Popen(ctrl_cmd, stdout=ctrl_log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            time.sleep(4.0)
            assert ctrl.poll() is None, "tank-controller --rt stopped early"
            policy, priority = sched_policy(ctrl.pid)
            locked_kib = vm_locked_kib(ctrl.pid)
            rc = ctrl.wait(timeout=60)
        finally:
            for p in (plant, dump):
                p.send_signal(signal.SIGTERM)
                p.wait(timeout=10)
    log = (tmp_path / "controller.log").read_text(errors="replace")
    assert rc == 0, log
    assert "warning: --rt" not in log, log
    assert (policy, priority) == (os.SCHED_FIFO, 50), f"policy {policy}, priority {priority}"
    assert locked_kib > 1024, f"only {locked_kib} kB locked: mlockall did not take"
    states = [ctrl_state(f) for f in loop_timing.read_bus_log(tmp_path / "bus.log") if f.can_id == CTRL_STATUS_ID]
    assert STATE_RUN in states and STATE_SAFE not in states, "the --rt run must reach RUN and never go SAFE"
