"""``hil run --sil``: the same scenario in one process, build/bin/tank-sil, instead of two processes on a CAN bus.

tank-sil links the controller node and the plant runner and joins them with an in-memory bus in lockstep
(docs/sil.md). Its command line is derived from the very command lines ``hil run`` gives tank-plant and
tank-controller (runner.plant_command, runner.controller_command), so a scenario means the same thing in both;
the runner's actions (kill_plant, the LCM commands) become tank-sil options. tank-sil writes run.lcmlog itself
(the messages the HIL recorder logs) and bus.log; the telemetry, metrics, plots and report come from the same
code as a HIL run's.
"""

from __future__ import annotations

import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from . import lcmtypes, report, telemetry
from .runner import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, RunError, RunOptions, controller_command, plant_command
from .scenario import Scenario

LOG_NAME = "sil.log"
EXIT_USAGE = 2
# Placeholders for what a SIL run has no use for; their options are dropped from the translated command lines.
_NO_IFACE = "sil0"
_NO_URL = "sil://"

# Options of the two processes' command lines and what tank-sil calls them (None: dropped, SIL has no bus, LCM
# network or time mode other than lockstep; the plant runs as long as the controller).
_PLANT_OPTIONS: dict[str, str | None] = {
    "--iface": None,
    "--lcm-url": None,
    "--time": None,
    "--duration": None,
    "--period": "--period",
    "--model": "--model",
    "--h1": "--h1",
    "--h2": "--h2",
    "--seed": "--seed",
    "--set": "--plant-set",
    "--events": "--plant-events",
    "--config": "--plant-config",
}
_CONTROLLER_OPTIONS: dict[str, str | None] = {
    "--iface": None,
    "--lcm-url": None,
    "--time": None,
    "--period": "--period",
    "--duration": "--duration",
    "--algorithm": "--algorithm",
    "--setpoint": "--setpoint",
    "--set": "--controller-set",
    "--events": "--controller-events",
    "--config": "--controller-config",
}


def executable(build_dir: Path) -> Path:
    exe = build_dir / "bin" / "tank-sil"
    if not exe.is_file():
        raise RunError(f"missing executable {exe}: build it with scripts/setup, or cmake --build {build_dir}")
    return exe


def _translate(cmd: list[str], table: dict[str, str | None], process: str) -> list[str]:
    """The options of one process's command line (without the executable and 'run') under tank-sil's names."""
    out: list[str] = []
    args = cmd[2:] if len(cmd) > 1 and cmd[1] == "run" else cmd[1:]
    if len(args) % 2 != 0:
        raise RunError(
            f"--sil: cannot translate the {process} command line {shlex.join(cmd)} (an option without value)"
        )
    for opt, value in zip(args[::2], args[1::2], strict=True):
        if opt not in table:
            raise RunError(f"--sil: the {process} option {opt} has no tank-sil equivalent (hiltools/sil.py)")
        name = table[opt]
        if name is not None:
            out += [name, value]
    return out


def unsupported(s: Scenario) -> list[str]:
    """The scenario's features a SIL run cannot reproduce, each named."""
    problems = []
    if s.time_mode != "lockstep":
        problems.append(
            f"time.mode = {s.time_mode}: SIL runs in lockstep only (the wall-clock pacing of two processes has no "
            "in-process equivalent); run it without --sil or with --time lockstep"
        )
    if s.controller_set.get("rig.profile") == "vendor":
        problems.append(
            "profile = vendor: tank-sil's in-process bus carries our own frames only, not a vendor's; run it "
            "over vcan (without --sil)"
        )
    return problems


def command(exe: Path, s: Scenario, out: Path, events: dict[str, Path | None]) -> list[str]:
    """tank-sil's command line for the scenario, with run.lcmlog and bus.log in out."""
    for problem in unsupported(s):
        raise RunError(f"--sil: scenario {s.name}: {problem}")
    plant = plant_command(Path("tank-plant"), s, _NO_IFACE, _NO_URL, events["plant"])
    ctrl = controller_command(Path("tank-controller"), s, _NO_IFACE, _NO_URL, events["controller"])
    cmd = [str(exe)] + _translate(ctrl, _CONTROLLER_OPTIONS, "tank-controller")
    cmd += _translate(plant, _PLANT_OPTIONS, "tank-plant")
    for e in s.timeline:
        if e.process != "runner":
            continue
        t = repr(e.t)
        if e.key == "kill_plant":
            cmd += ["--kill-plant", t]
        elif e.key == "command_setpoint":
            cmd += ["--command-setpoint", f"{t}:{e.value}"]
        elif e.key == "command_reset":
            cmd += ["--command-reset", t]
        else:
            raise RunError(f"--sil: scenario {s.name}: runner action {e.key} ({e.source}) has no SIL equivalent")
    cmd += ["--lcm-log", str(out / report.LOG_NAME), "--bus-log", str(out / report.BUS_LOG_NAME)]
    return cmd


def _tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return "  | (no log)"
    return "\n".join("  | " + x for x in text[-lines:]) or "  | (empty log)"


def run(opts: RunOptions) -> int:
    """Runs the scenario in tank-sil and writes the outputs of a HIL run; returns hil run's exit status."""
    s = opts.scenario
    exe = executable(opts.build_dir)
    out = opts.out_dir
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, bool] = {}
    events: dict[str, Path | None] = {}
    for process in ("plant", "controller"):
        path = out / f"{process}.events"
        path.write_text(s.events_file_text(process))
        files[path.name] = True
        events[process] = path if s.events_for(process) else None
    cmd = command(exe, s, out, events)
    (out / report.LOG_NAME).unlink(missing_ok=True)
    log_path = out / LOG_NAME
    problems: list[str] = []
    notes: list[str] = []
    interrupted = False
    wall_start = time.monotonic()
    with log_path.open("wb") as log:
        log.write(("$ " + shlex.join(cmd) + "\n").encode())
        log.flush()
        try:
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        except OSError as exc:
            raise RunError(f"cannot start tank-sil ({exe}): {exc.strerror}") from exc
        try:
            rc = proc.wait()
        except KeyboardInterrupt:
            # tank-sil stops at the end of the period, as tank-controller does on SIGINT.
            proc.send_signal(signal.SIGINT)
            rc = proc.wait()
            interrupted = True
            problems.append("interrupted: stopped tank-sil, kept what was recorded")
    files[LOG_NAME] = True
    for name in (report.LOG_NAME, report.BUS_LOG_NAME):
        files[name] = (out / name).exists()
    if rc == EXIT_USAGE:
        raise RunError(
            f"tank-sil refused the scenario (exit status 2); its log ({log_path}) ends with:\n{_tail(log_path)}"
        )
    if rc != 0 and not interrupted:
        problems.append(f"tank-sil stopped with exit status {rc}; its log ends with:\n{_tail(log_path)}")
    for e in s.timeline:
        if e.key == "kill_plant":
            notes.append(f"the plant stopped answering (kill_plant) at controller time {e.t:.2f} s")
    run_info: dict[str, Any] = {
        "controller": s.algorithm,
        "model": s.model,
        "time_mode": s.time_mode,
        "sil": True,
        "wall_time_s": round(time.monotonic() - wall_start, 2),
        "interrupted": interrupted,
        "plant_killed_at_s": next((e.t for e in s.timeline if e.key == "kill_plant"), None),
        "problems": problems,
        "notes": notes,
        "processes": [{"name": "tank-sil", "exit": f"exit status {rc}", "command": shlex.join(cmd)}],
        "files": files,
    }
    for line in notes + problems:
        print(f"hil: {line}", file=sys.stderr)
    if not files[report.LOG_NAME]:
        report.write_json(out / "run.json", run_info)
        print(f"hil: tank-sil wrote no {report.LOG_NAME}; nothing to analyse (log in {log_path})", file=sys.stderr)
        return EXIT_INTERRUPTED if interrupted else EXIT_FAILED
    lcmtypes.load_types(opts.build_dir)
    tel = telemetry.read_log(out / report.LOG_NAME, opts.build_dir, join="utime")
    title = f"{s.name}: {'PID' if s.algorithm == 'pid' else 'fuzzy PID'}, {s.model} plant (SIL)"
    report.write_outputs(tel, s, out, run_info, title, with_plots=opts.plots)
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if not problems else EXIT_FAILED
