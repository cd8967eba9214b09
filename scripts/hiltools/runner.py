"""``hil run``: one experiment on a CAN bus with tank-plant and tank-controller, recorded and analysed.

Order of events: the recorder (LCM, every channel, into run.lcmlog), candump (bus.log) and, for a bus-level
fault, ``tank-bus inject`` (bus-inject.log) start first, then the plant, then the controller. Every timed action
is done by a process in its own time (the plant's run.die, the controller's hmi.* and inject.stall events, the
injector counting SYNC frames), so it lands on its period however far the recorder lags. The runner follows the
controller's telemetry (TANK_CONTROLLER_STATUS) to show progress and to notice a stall. The controller ends the
run itself after --duration controller time; the plant is stopped after it (SIGTERM, then SIGKILL after a grace
period), then the injector and candump. Whatever happens (Ctrl-C, SIGTERM, a stop file, a process that dies, a
stall), every process is stopped, and what was recorded is kept and analysed.
"""

from __future__ import annotations

import argparse
import os
import random
import select
import shlex
import shutil
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import lcm

from . import dbc, lcmtypes, report, telemetry
from .lcmtypes import CH_STATUS
from .scenario import Scenario

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
LOG_TAIL_LINES = 15


class RunError(RuntimeError):
    """The run cannot start (missing executable, no bus); the message says what to do."""


@dataclass
class RunOptions:
    scenario: Scenario
    out_dir: Path
    build_dir: Path
    iface: str = "vcan0"
    lcm_url: str | None = None
    stall_timeout_s: float = 20.0
    grace_s: float = 3.0
    progress: bool = True
    plots: bool = True
    stop_file: Path | None = None
    sil: bool = False  # tank-sil in one process instead of both processes on the bus (hiltools.sil)

    @classmethod
    def from_args(cls, args: argparse.Namespace, scenario: Scenario, out_dir: Path, build_dir: Path) -> RunOptions:
        """The options of the run-related command-line flags every run-starting subcommand shares."""
        return cls(
            scenario=scenario,
            out_dir=out_dir,
            build_dir=build_dir,
            iface=args.iface,
            lcm_url=args.lcm_url,
            stall_timeout_s=args.stall_timeout,
            grace_s=args.grace,
            progress=not args.no_progress,
            plots=not getattr(args, "no_plots", False),
            stop_file=args.stop_file,
            sil=getattr(args, "sil", False),
        )


@dataclass
class Proc:
    name: str
    command: list[str]
    log_path: Path
    popen: subprocess.Popen[bytes]
    log_file: IO[bytes]
    expected_exit: bool = False
    exit_status: int | None = None

    def poll(self) -> int | None:
        if self.exit_status is None:
            self.exit_status = self.popen.poll()
        return self.exit_status

    def tail(self, lines: int = LOG_TAIL_LINES) -> str:
        self.log_file.flush()
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return "(no log)"
        return "\n".join("  | " + x for x in text[-lines:]) or "  | (empty log)"

    def describe_exit(self) -> str:
        rc = self.poll()
        if rc is None:
            return "running"
        if rc < 0:
            try:
                return f"killed by {signal.Signals(-rc).name}"
            except ValueError:
                return f"killed by signal {-rc}"
        return f"exit status {rc}"

    def stop(self, grace_s: float, sig: int = signal.SIGTERM) -> None:
        """SIGTERM (or sig), wait up to grace_s, then SIGKILL. Only this process is signalled."""
        if self.poll() is None:
            self.expected_exit = True
            try:
                self.popen.send_signal(sig)
                self.exit_status = self.popen.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.exit_status = self.popen.wait()
        self.log_file.close()


def injector_command(build_dir: Path, s: Scenario, iface: str) -> list[str] | None:
    """``tank-bus inject`` for the scenario's bus-level fault (None without one)."""
    if s.injection is None:
        return None
    exe = build_dir / "bin" / "tank-bus"
    if not os.access(exe, os.X_OK):
        raise RunError(f"missing executable {exe} (the bus fault injector): build it with scripts/setup")
    return [str(exe), "inject", "--iface", iface] + s.injection.args(s.period_s)


def plant_dies_at(s: Scenario) -> float | None:
    """Plant time of the scenario's run.die event (kill_plant), if any."""
    return next((e.t for e in s.events_for("plant") if e.key == "run.die"), None)


def executables(build_dir: Path) -> tuple[Path, Path]:
    plant = build_dir / "bin" / "tank-plant"
    ctrl = build_dir / "bin" / "tank-controller"
    missing = [str(p) for p in (plant, ctrl) if not os.access(p, os.X_OK)]
    if missing:
        raise RunError(
            f"missing executable(s) {', '.join(missing)}: build them with scripts/setup, or "
            f"cmake -S {lcmtypes.REPO} -B {build_dir} -G Ninja && cmake --build {build_dir} (or pass --build-dir)"
        )
    return plant, ctrl


# Receive buffer asked for (bytes; the kernel caps it at net.core.rmem_max). The default (about 200 kB) holds
# well under a second of lockstep telemetry; a recorder that is descheduled for longer would lose messages.
RECV_BUF_BYTES = 4 * 1024 * 1024


def private_lcm_url() -> str:
    """A multicast port of its own, so parallel runs (and tests) do not see each other's messages."""
    return f"udpm://239.255.76.67:{random.randint(20000, 60000)}?ttl=0&recv_buf_size={RECV_BUF_BYTES}"


def _time_args(s: Scenario) -> list[str]:
    args = ["--time", s.time_mode, "--period", repr(s.period_s)]
    if s.time_mode == "scaled":
        args += ["--scale", repr(s.scale)]
    return args


def _rig_config_args(s: Scenario) -> list[str]:
    """The scenario's rig_config for both processes (applied first, before every other option)."""
    return ["--config", str(s.rig_config)] if s.rig_config is not None else []


def plant_command(exe: Path, s: Scenario, iface: str, url: str, events: Path | None) -> list[str]:
    cmd = [str(exe), "run", "--iface", iface, "--lcm-url", url] + _rig_config_args(s) + _time_args(s)
    cmd += ["--duration", "0", "--model", s.model, "--h1", repr(s.h1_init_cm), "--h2", repr(s.h2_init_cm)]
    if s.time_mode != "lockstep":
        # The scenario's initial state is the state at the controller's first period, as in lockstep: the
        # emulated rig holds it until the first SYNC instead of drifting while the controller starts.
        cmd += ["--set", "time.start=first_sync"]
    if s.seed is not None:
        cmd += ["--seed", str(s.seed)]
    if s.qp_init_cm3s is not None:
        cmd += ["--set", f"model.qp_init={s.qp_init_cm3s!r}"]
    if events is not None:
        cmd += ["--events", str(events)]
    for key, value in s.plant_set.items():
        cmd += ["--set", f"{key}={value}"]
    return cmd


def controller_command(exe: Path, s: Scenario, iface: str, url: str, events: Path | None) -> list[str]:
    cmd = [str(exe), "run", "--iface", iface, "--lcm-url", url] + _rig_config_args(s) + _time_args(s)
    cmd += ["--duration", repr(s.duration_s), "--algorithm", s.algorithm, "--setpoint", repr(s.setpoint_cm)]
    if events is not None:
        cmd += ["--events", str(events)]
    for key, value in s.controller_set.items():
        cmd += ["--set", f"{key}={value}"]
    return cmd


@dataclass
class _Recorder:
    """Writes every LCM message into an event log and keeps the controller's latest status.

    The handler does as little as it can (the log write, and the controller time read straight from the
    encoded status): in the UML sandbox a recorder that decodes every message falls behind lockstep telemetry.
    """

    lc: lcm.LCM
    log: lcm.EventLog
    types: Any
    messages: int = 0
    status_count: int = 0
    last_utime: int = -1
    subscription: Any = field(default=None)
    # Called with each status's controller time (us), so timed actions happen at the first period reaching them.
    on_status: Callable[[int], None] | None = None
    _last_data: bytes = b""
    _decoded: Any = None
    _fingerprint: bytes = b""

    def __post_init__(self) -> None:
        self._fingerprint = self.types.controller_status_t._get_packed_fingerprint()

    def handler(self, channel: str, data: bytes) -> None:
        self.log.write_event(int(time.time() * 1e6), channel, data)
        self.messages += 1
        if channel == CH_STATUS and data[:8] == self._fingerprint:
            # controller_status_t starts with int64 utime after the 8-byte fingerprint (LCM: big-endian).
            self.last_utime = struct.unpack_from(">q", data, 8)[0]
            self._last_data = data
            self._decoded = None
            self.status_count += 1
            if self.on_status is not None:
                self.on_status(self.last_utime)

    @property
    def last_status(self) -> Any:
        """The latest controller_status_t, decoded on demand (None before the first)."""
        if self._decoded is None and self._last_data:
            self._decoded = self.types.controller_status_t.decode(self._last_data)
        return self._decoded


# Wall seconds between the run loop's looks at the log tank-record writes (it flushes every 20 ms batch).
FOLLOW_S = 0.05
# Environment switch: TANK_HIL_RECORDER=python records with the Python LCM handler and candump (the recorder of
# before tank-record; bench/hil_lockstep.py compares both). Default: build/bin/tank-record.
RECORDER_ENV = "TANK_HIL_RECORDER"
READY_TIMEOUT_S = 10.0


@dataclass
class _LogFollower:
    """Follows the LCM event log that tank-record writes: counts its messages and keeps the controller's latest
    status, as _Recorder does for messages it handles itself (the same attributes, read by the run loop)."""

    path: Path
    types: Any
    messages: int = 0
    status_count: int = 0
    last_utime: int = -1
    _offset: int = 0
    _pending: bytes = b""
    _last_data: bytes = b""
    _decoded: Any = None
    _fingerprint: bytes = b""

    def __post_init__(self) -> None:
        self._fingerprint = self.types.controller_status_t._get_packed_fingerprint()

    def poll(self) -> None:
        """Reads what was appended since the last call (whole events; a partial one waits for the next)."""
        try:
            with self.path.open("rb") as f:
                f.seek(self._offset)
                new = f.read()
        except OSError:
            return
        if not new:
            return
        self._offset += len(new)
        buf = self._pending + new
        events, pos = telemetry.parse_events(buf)
        self.messages += len(events)
        for _, channel, data in events:
            if channel == CH_STATUS and data[:8] == self._fingerprint:
                # controller_status_t starts with int64 utime after the 8-byte fingerprint (LCM: big-endian).
                self.last_utime = struct.unpack_from(">q", data, 8)[0]
                self._last_data = data
                self._decoded = None
                self.status_count += 1
        self._pending = buf[pos:]

    @property
    def last_status(self) -> Any:
        """The latest controller_status_t, decoded on demand (None before the first)."""
        if self._decoded is None and self._last_data:
            self._decoded = self.types.controller_status_t.decode(self._last_data)
        return self._decoded


def _recorder_summary(text: str) -> dict[str, int]:
    """The counters of tank-record's last line ("tank-record: summary key=N ..."), {} without one."""
    for line in reversed(text.splitlines()):
        if line.startswith("tank-record: summary "):
            return {k: int(v) for k, v in (w.split("=", 1) for w in line.split()[2:] if "=" in w)}
    return {}


def use_c_recorder(build_dir: Path, url: str) -> bool:
    """tank-record records the run unless RECORDER_ENV says python, it is not built (an older build tree) or the
    URL is not udpm (what it reads)."""
    if os.environ.get(RECORDER_ENV, "c") == "python":
        return False
    return os.access(build_dir / "bin" / "tank-record", os.X_OK) and url.startswith("udpm://")


def _start_c_recorder(build_dir: Path, iface: str, url: str, out: Path) -> Proc:
    """Starts tank-record and waits for its 'ready' (both sockets listen); RunError with its output if it fails."""
    cmd = [
        str(build_dir / "bin" / "tank-record"),
        "--iface",
        iface,
        "--bus-log",
        str(out / report.BUS_LOG_NAME),
        "--lcm-url",
        url,
        "--lcm-log",
        str(out / report.LOG_NAME),
    ]
    popen = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
    )
    assert popen.stdout is not None
    ready, _, _ = select.select([popen.stdout], [], [], READY_TIMEOUT_S)
    line = popen.stdout.readline() if ready else b""
    if line.strip() != b"ready":
        if popen.poll() is None:
            popen.kill()
        rest = popen.stdout.read().decode(errors="replace")
        popen.wait()
        raise RunError(
            f"tank-record did not start ({shlex.join(cmd)}): {(line.decode() + rest).strip() or 'no answer'}"
        )
    return Proc("tank-record", cmd, out / report.BUS_LOG_NAME, popen, popen.stdout)


class _Stop:
    """SIGINT/SIGTERM set a flag that the run loop polls; a second one makes the stop immediate."""

    def __init__(self) -> None:
        self.requested = 0
        self.signal_name = ""
        self.old: dict[int, Any] = {}

    def __enter__(self) -> _Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.old[sig] = signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.requested += 1
        self.signal_name = signal.Signals(signum).name

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self.old.items():
            signal.signal(sig, handler)


# Messages handled per wake-up before the loop's checks run again: the checks cost system calls, which are slow
# in the User-Mode Linux sandbox, and a recorder doing them after every message falls behind lockstep telemetry.
BATCH_MESSAGES = 2000
# Messages LCM may queue for the recorder while it is busy (about 50 s of lockstep telemetry).
QUEUE_CAPACITY = 100000
DRAIN_QUIET_S = 0.3
DRAIN_MAX_S = 10.0


def _handle(lc: lcm.LCM, timeout_ms: int, stop: _Stop | None = None) -> None:
    """Waits up to timeout_ms for a message, then handles everything already queued (up to BATCH_MESSAGES).

    Survives a signal arriving during the wait (LCM reports EINTR as OSError)."""
    try:
        if lc.handle_timeout(timeout_ms) > 0:
            for _ in range(BATCH_MESSAGES):
                if lc.handle_timeout(0) <= 0:
                    break
    except OSError:
        # The C call returns before Python has run the signal handler; it runs at the next instruction.
        time.sleep(0)
        if stop is None or not stop.requested:
            raise


def _stop_c_recorder(proc: Proc, grace_s: float) -> dict[str, int]:
    """SIGTERM (tank-record then writes what is queued), SIGKILL after grace_s; its summary counters."""
    if proc.poll() is None:
        proc.expected_exit = True
        proc.popen.send_signal(signal.SIGTERM)
        try:
            proc.exit_status = proc.popen.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.popen.kill()
            proc.exit_status = proc.popen.wait()
    text = proc.log_file.read().decode(errors="replace")
    proc.log_file.close()
    return _recorder_summary(text)


def _start(name: str, cmd: list[str], out_dir: Path) -> Proc:
    log_path = out_dir / f"{name.replace('tank-', '')}.log"
    log_file = log_path.open("wb")
    log_file.write(("$ " + shlex.join(cmd) + "\n").encode())
    log_file.flush()
    try:
        popen = subprocess.Popen(
            cmd, stdout=log_file, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
        )
    except OSError as exc:
        log_file.close()
        raise RunError(f"cannot start {name} ({cmd[0]}): {exc.strerror}") from exc
    return Proc(name, cmd, log_path, popen, log_file)


def _progress_bar(opts: RunOptions) -> Any:
    if not opts.progress:
        return None
    from tqdm import tqdm

    s = opts.scenario
    return tqdm(
        total=round(s.duration_s, 2),
        desc=f"{s.name} {s.algorithm}",
        unit="s",
        file=sys.stderr,
        mininterval=0.5,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s "
        "controller time [{elapsed}<{remaining}] {postfix}",
    )


def run(opts: RunOptions) -> int:
    """Runs the scenario; returns the exit status of ``hil run`` (0, 1 failed, 130 interrupted)."""
    if opts.sil:
        from . import sil

        return sil.run(opts)
    s = opts.scenario
    plant_exe, ctrl_exe = executables(opts.build_dir)
    inject_cmd = injector_command(opts.build_dir, s, opts.iface)
    if not Path("/sys/class/net", opts.iface).exists():
        raise RunError(
            f"no CAN interface {opts.iface} here: run through scripts/vcan-sandbox (hil does that itself "
            f"when started outside it)"
        )
    out = opts.out_dir
    out.mkdir(parents=True, exist_ok=True)
    types = lcmtypes.load_types(opts.build_dir)
    url = opts.lcm_url or private_lcm_url()
    files: dict[str, bool] = {}
    events_paths: dict[str, Path | None] = {}
    for process in ("plant", "controller"):
        path = out / f"{process}.events"
        path.write_text(s.events_file_text(process))
        files[path.name] = True
        events_paths[process] = path if s.events_for(process) else None

    # tank-record writes run.lcmlog and bus.log and the loop follows the log; without it (RECORDER_ENV) a Python
    # LCM handler writes run.lcmlog and candump bus.log.
    c_recorder = use_c_recorder(opts.build_dir, url)
    lc: lcm.LCM | None = None
    rec: _Recorder | _LogFollower
    recorder: Proc | None = None
    if c_recorder:
        rec = _LogFollower(out / report.LOG_NAME, types)
    else:
        lc = lcm.LCM(url)
        rec = _Recorder(lc, lcm.EventLog(str(out / report.LOG_NAME), "w", overwrite=True), types)
        rec.subscription = lc.subscribe(".*", rec.handler)
        # LCM drops messages beyond a subscription's queue capacity (default 30) when the handler falls behind.
        rec.subscription.set_queue_capacity(QUEUE_CAPACITY)
    files[report.LOG_NAME] = True

    def wait(timeout_ms: int) -> None:
        """Takes in what was recorded meanwhile: LCM messages (Python handler), or the log tank-record wrote."""
        if lc is not None:
            _handle(lc, timeout_ms, stop)
        else:
            time.sleep(max(timeout_ms / 1000.0, FOLLOW_S))
            assert isinstance(rec, _LogFollower)
            rec.poll()

    problems: list[str] = []
    notes: list[str] = []
    procs: list[Proc] = []
    candump: Proc | None = None
    injector: Proc | None = None
    interrupted = False
    killed_plant_at = plant_dies_at(s)
    wall_start = time.monotonic()
    bar = None
    with _Stop() as stop:
        try:
            if c_recorder:
                recorder = _start_c_recorder(opts.build_dir, opts.iface, url, out)
                files[report.BUS_LOG_NAME] = True
            elif shutil.which("candump"):
                candump_log = (out / report.BUS_LOG_NAME).open("wb")
                cd = subprocess.Popen(
                    ["candump", "-L", opts.iface],
                    stdout=candump_log,
                    stderr=subprocess.DEVNULL,
                    stdin=subprocess.DEVNULL,
                    start_new_session=True,
                )
                candump = Proc("candump", ["candump", "-L", opts.iface], out / report.BUS_LOG_NAME, cd, candump_log)
                files[report.BUS_LOG_NAME] = True
            else:
                notes.append("candump not found (Debian package can-utils): no bus.log recorded")
            if inject_cmd is not None:
                # Before the controller: the injector's clock is the count of its SYNC frames from SYNC 0.
                injector = _start("tank-bus-inject", inject_cmd, out)
                injector.expected_exit = True
                files["bus-inject.log"] = True
            plant = _start("tank-plant", plant_command(plant_exe, s, opts.iface, url, events_paths["plant"]), out)
            procs.append(plant)
            files["plant.log"] = True
            # A run.die event ends the plant on purpose (exit status 137, as SIGKILL would).
            plant.expected_exit = killed_plant_at is not None
            # Give the plant its socket before the controller's first SYNC; a plant that fails at once is caught here.
            t_wait = time.monotonic() + 0.3
            while time.monotonic() < t_wait and plant.poll() is None:
                wait(20)
            ctrl = None
            if plant.poll() is None:
                ctrl = _start(
                    "tank-controller", controller_command(ctrl_exe, s, opts.iface, url, events_paths["controller"]), out
                )
                procs.append(ctrl)
                files["controller.log"] = True
            else:
                problems.append(f"tank-plant stopped at start-up ({plant.describe_exit()}); its log:\n{plant.tail()}")
            bar = _progress_bar(opts)
            last_utime = -1
            last_progress = time.monotonic()
            shown = 0.0
            while ctrl is not None:
                if stop.requested or (opts.stop_file is not None and opts.stop_file.exists()):
                    interrupted = True
                    why = stop.signal_name or f"stop file {opts.stop_file}"
                    problems.append(
                        f"interrupted ({why}) at controller time {max(last_utime, 0) / 1e6:.2f} s: "
                        "stopped both processes, kept what was recorded"
                    )
                    break
                wait(50)
                now = time.monotonic()
                if rec.last_utime > last_utime:
                    last_utime = rec.last_utime
                    last_progress = now
                t_ctrl = max(last_utime, 0) / 1e6
                if bar is not None and t_ctrl - shown >= 0.1:
                    st = rec.last_status
                    bar.update(round(min(t_ctrl, s.duration_s) - shown, 2))
                    shown = min(t_ctrl, s.duration_s)
                    bar.set_postfix_str(
                        f"{dbc.state_names().get(st.state, st.state) if st else '-'} "
                        f"H2 {st.h2_cm if st else float('nan'):.3f} cm",
                        refresh=False,
                    )
                if ctrl.poll() is not None:
                    if ctrl.exit_status != 0:
                        problems.append(
                            f"tank-controller stopped with {ctrl.describe_exit()}; its log ends with:\n{ctrl.tail()}"
                        )
                    break
                if plant.poll() is not None and not plant.expected_exit:
                    problems.append(
                        f"tank-plant stopped unexpectedly at controller time {t_ctrl:.2f} s "
                        f"({plant.describe_exit()}); its log ends with:\n{plant.tail()}"
                    )
                    break
                if now - last_progress > opts.stall_timeout_s:
                    what = (
                        f"last controller time {t_ctrl:.2f} s"
                        if last_utime >= 0
                        else f"no {CH_STATUS} message received at all on {url}"
                    )
                    problems.append(
                        f"no telemetry progress for {opts.stall_timeout_s:g} s of wall time ({what}); "
                        f"aborted. tank-controller log ends with:\n{ctrl.tail()}"
                    )
                    break
            # Let the last messages in flight (and those queued behind a busy recorder) in before the log is
            # closed: until nothing arrived for DRAIN_QUIET_S, at most DRAIN_MAX_S.
            t_drain = time.monotonic() + DRAIN_MAX_S
            seen = rec.messages
            quiet_since = time.monotonic()
            finished = ctrl is not None and ctrl.poll() is not None
            while finished and time.monotonic() < t_drain and time.monotonic() - quiet_since < DRAIN_QUIET_S:
                wait(20)
                if rec.messages != seen:
                    seen = rec.messages
                    quiet_since = time.monotonic()
        finally:
            if bar is not None:
                bar.close()
            grace = 0.2 if stop.requested > 1 else opts.grace_s
            for p in reversed(procs):  # controller first, then plant
                p.stop(grace)
            if injector is not None:
                injector.stop(grace)
            if candump is not None:
                candump.stop(grace)
            if recorder is not None:
                summary = _stop_c_recorder(recorder, grace)
                assert isinstance(rec, _LogFollower)
                rec.poll()
                lost = summary.get("can_dropped", 0) + summary.get("lcm_dropped", 0)
                if not summary:
                    notes.append(f"tank-record ended without its summary ({recorder.describe_exit()})")
                elif lost or summary.get("lcm_unrecorded", 0):
                    notes.append(
                        f"tank-record: the kernel dropped {summary.get('can_dropped', 0)} CAN frames and "
                        f"{summary.get('lcm_dropped', 0)} LCM datagrams; {summary.get('lcm_unrecorded', 0)} "
                        "LCM messages (fragmented or not LCM) were not recorded"
                    )
            if lc is not None:
                assert isinstance(rec, _Recorder)
                lc.unsubscribe(rec.subscription)
                rec.log.close()
    if killed_plant_at is not None:
        notes.append(
            f"tank-plant died by its run.die event at plant time {killed_plant_at:.2f} s "
            f"({next((p.describe_exit() for p in procs if p.name == 'tank-plant'), 'not started')})"
        )
    run_info: dict[str, Any] = {
        "controller": s.algorithm,
        "model": s.model,
        "time_mode": s.time_mode,
        "lcm_url": url,
        "iface": opts.iface,
        "wall_time_s": round(time.monotonic() - wall_start, 2),
        "interrupted": interrupted,
        "plant_killed_at_s": killed_plant_at,
        "problems": problems,
        "notes": notes,
        "processes": [
            {"name": p.name, "exit": p.describe_exit(), "command": shlex.join(p.command)}
            for p in procs + ([injector] if injector is not None else [])
        ],
        "files": files,
        "messages_recorded": rec.messages,
    }
    ok = not interrupted and not problems
    for line in notes + problems:
        print(f"hil: {line}", file=sys.stderr)
    if rec.status_count == 0:
        print(f"hil: no controller telemetry was recorded; nothing to analyse (logs in {out})", file=sys.stderr)
        report.write_json(out / "run.json", run_info)
        return EXIT_INTERRUPTED if interrupted else EXIT_FAILED
    # Lockstep: both processes stamp their messages with the same plant time, so truth joins on it exactly.
    tel = telemetry.read_log(out / report.LOG_NAME, opts.build_dir, join="utime" if s.time_mode == "lockstep" else None)
    title = f"{s.name}: {'PID' if s.algorithm == 'pid' else 'fuzzy PID'}, {s.model} plant"
    result = report.write_outputs(tel, s, out, run_info, title, with_plots=opts.plots)
    missing = result["states"]["missing_periods"]
    if missing:
        print(
            f"hil: {missing} controller periods are missing from {report.LOG_NAME} (LCM messages lost)", file=sys.stderr
        )
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if ok else EXIT_FAILED
