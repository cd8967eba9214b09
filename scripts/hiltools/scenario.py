"""Experiment scenarios: TOML files in scenarios/ (format: docs/experiments.md), validated field by field.

A scenario is translated into what the two processes take (docs/contracts.md section 4): command-line options,
``--set SECTION.KEY=VALUE`` overrides and one events file per process (``T_S KEY VALUE`` lines). Every timed
action is carried out by a process in its own time (defect 8 of issue 11): the plant dies by its own run.die
event, HMI commands and stalls are controller events, and a bus-level fault is a ``tank-bus inject`` process that
counts the controller's SYNC frames. The optional ``[expect]`` table holds the bounds a fault campaign checks.
Every problem is reported as ``FILE: FIELD: PROBLEM``, e.g. ``scenarios/x.toml: timeline[2].t: must be a number
>= 0``.
"""

from __future__ import annotations

import configparser
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import config_doc

REPO = Path(__file__).resolve().parents[2]
SCENARIO_DIR = REPO / "scenarios"

# Choices and limits are the processes' own (their key tables, hiltools.config_doc); a scenario's default time
# mode, lockstep, comes first.
TIME_MODES = ("lockstep",) + tuple(m for m in config_doc.choices("controller", "time.mode") if m != "lockstep")
PLANT_MODELS = config_doc.choices("plant", "model.type")
ALGORITHMS = config_doc.choices("controller", "control.algorithm")
MODES = config_doc.choices("controller", "control.mode")
SENSOR_FAULTS = config_doc.choices("plant", "level1.fault")
PUMP_FAULTS = config_doc.choices("plant", "pump.fault")
# What the rig is on the bus (rig.profile of both processes): native nodes, or a CiA 401 module (docs/real-rig.md).
PROFILES = tuple(
    p for p in config_doc.choices("controller", "rig.profile") if p in config_doc.choices("plant", "rig.profile")
)
# Tank heights (cm): levels, setpoints and bands of a scenario stay below them.
RIM1_CM = config_doc.default_number("plant", "model.rim1")
RIM2_CM = config_doc.default_number("plant", "model.rim2")
QMAX_CM3S = config_doc.default_number("plant", "model.qmax")
_SET_KEY = re.compile(r"^[a-z][a-z0-9_]*\.[a-z][a-z0-9_.]*$")


BUS_FAULTS = ("flood", "garbage", "duplicate", "forge", "error_frames", "bus_off")
REACTIONS = ("SAFE", "degraded", "warning", "none", "any")
FAULT_CLASSES = ("sensor", "pump", "tank", "process", "bus", "switch", "none", "other")
_BIT_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class Event:
    """One timed change; t in controller (= plant) time, s."""

    t: float
    process: str  # "plant" or "controller" (their events files), "injector" (tank-bus inject)
    key: str  # events-file key, or the injector's fault
    value: str  # as written into the events file
    kind: str  # setpoint, disturbance, fault, algorithm, reset, action
    source: str  # the scenario field it came from, for messages


@dataclass(frozen=True)
class Injection:
    """A bus-level fault: ``tank-bus inject --fault KIND`` from t for duration_s (controller time; bus_off: wall)."""

    kind: str
    t: float
    duration_s: float
    rate_hz: float | None = None
    value_cm: float | None = None
    can_id: int | None = None

    def args(self, period_s: float) -> list[str]:
        out = ["--fault", self.kind, "--at", repr(self.t), "--duration", repr(self.duration_s)]
        out += ["--period", repr(period_s)]
        if self.rate_hz is not None:
            out += ["--rate", repr(self.rate_hz)]
        if self.value_cm is not None:
            out += ["--value", repr(self.value_cm)]
        if self.can_id is not None:
            out += ["--id", str(self.can_id)]
        return out


@dataclass(frozen=True)
class Expect:
    """The bounds of a fault-campaign row ([expect]; docs/experiments.md). None: not checked."""

    fault: str  # what is injected, for the table
    where: str  # where it is injected
    fault_class: str  # FMEA class (docs/safety.md): sensor, pump, tank, process, bus, none
    ci: bool  # part of the CI subset (hil campaign --subset ci)
    reaction: str  # SAFE, degraded, warning, none (no trip) or any (either: only the bounds count)
    bits: tuple[str, ...]  # fault bits allowed as the detecting check (empty: any)
    from_s: float | None  # the injection time (default: the first fault/action of the timeline)
    detect_within_s: float | None
    pump_off_within_s: float | None
    max_h1_cm: float | None
    max_h2_cm: float | None
    max_spilled_cm3: float | None


@dataclass(frozen=True)
class MetricsConfig:
    settling_threshold: float = 0.02
    rise_time_limits: tuple[float, float] = (0.1, 0.9)
    recovery_band_cm: float = 0.05
    final_window_s: float = 2.0


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    description: str
    duration_s: float
    time_mode: str
    scale: float
    period_s: float
    model: str
    h1_init_cm: float
    h2_init_cm: float
    qp_init_cm3s: float | None
    seed: int | None
    plant_set: dict[str, str]
    algorithm: str
    setpoint_cm: float
    controller_set: dict[str, str]
    metrics: MetricsConfig
    timeline: tuple[Event, ...]
    notes: tuple[str, ...] = field(default=())
    injection: Injection | None = None
    expect: Expect | None = None
    # A config file both processes load first (--config), e.g. the [vendor] map `hil vendor-map` writes.
    rig_config: Path | None = None

    def with_overrides(
        self,
        algorithm: str | None = None,
        model: str | None = None,
        time_mode: str | None = None,
        duration_s: float | None = None,
    ) -> Scenario:
        """A copy with command-line overrides applied (each checked like the file's field)."""
        out = self
        if algorithm is not None:
            _check_choice("--controller", algorithm, ALGORITHMS)
            out = replace(out, algorithm=algorithm)
        if model is not None:
            _check_choice("--model", model, PLANT_MODELS)
            out = replace(out, model=model)
        if time_mode is not None:
            _check_choice("--time", time_mode, TIME_MODES)
            out = replace(out, time_mode=time_mode)
        if duration_s is not None:
            if not (math.isfinite(duration_s) and duration_s > 0):
                raise ScenarioError(f"--duration: must be a number > 0 (got {duration_s})")
            out = replace(out, duration_s=duration_s)
        return out

    def events_for(self, process: str) -> list[Event]:
        return [e for e in self.timeline if e.process == process]

    def events_file_text(self, process: str) -> str:
        """The events file of 'plant' or 'controller' (docs/contracts.md section 4)."""
        lines = [f"# {process} events of scenario {self.name} ({self.path})"]
        for e in self.events_for(process):
            lines.append(f"{_fmt(e.t)} {e.key} {e.value}")
        return "\n".join(lines) + "\n"

    def disturbance_times(self) -> list[float]:
        return sorted({e.t for e in self.timeline if e.kind == "disturbance"})

    def fault_times(self) -> list[float]:
        times = {e.t for e in self.timeline if e.kind in ("fault", "action")}
        if self.injection is not None:
            times.add(self.injection.t)
        return sorted(times)


def _fmt(x: float) -> str:
    return repr(float(x)) if not float(x).is_integer() else f"{float(x):.1f}"


def _check_choice(where: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ScenarioError(f"{where}: '{value}' is not allowed; allowed: {', '.join(allowed)}")


class _Reader:
    """Typed access to a TOML table with errors that name FILE: FIELD."""

    def __init__(self, path: Path, table: dict[str, Any], prefix: str) -> None:
        self.path = path
        self.table = table
        self.prefix = prefix
        self.used: set[str] = set()

    def where(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.path}: {self.where(key)}: {problem}")

    def _get(self, key: str, required: bool) -> Any:
        self.used.add(key)
        if key not in self.table:
            if required:
                raise self.fail(key, "missing (required)")
            return None
        return self.table[key]

    def number(
        self,
        key: str,
        default: float | None = None,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
        required: bool = False,
    ) -> float:
        v = self._get(key, required and default is None)
        if v is None:
            assert default is not None
            return default
        bound = _bound_text(lo, hi, lo_open)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise self.fail(key, f"must be a number{bound} (got {v!r})")
        x = float(v)
        if (lo is not None and (x < lo or (lo_open and x == lo))) or (hi is not None and x > hi):
            raise self.fail(key, f"must be a number{bound} (got {v!r})")
        return x

    def integer(self, key: str, lo: int = 0) -> int | None:
        v = self._get(key, False)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise self.fail(key, f"must be an integer >= {lo} (got {v!r})")
        return v

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        v = self._get(key, default is None)
        if v is None:
            assert default is not None
            return default
        if not isinstance(v, str):
            raise self.fail(key, f"must be a string (got {v!r})")
        if choices is not None and v not in choices:
            raise self.fail(key, f"'{v}' is not allowed; allowed: {', '.join(choices)}")
        return v

    def boolean(self, key: str) -> bool | None:
        v = self._get(key, False)
        if v is None:
            return None
        if not isinstance(v, bool):
            raise self.fail(key, f"must be true or false (got {v!r})")
        return v

    def table_of(self, key: str) -> dict[str, Any]:
        v = self._get(key, False)
        if v is None:
            return {}
        if not isinstance(v, dict):
            raise self.fail(key, f"must be a table (got {v!r})")
        return v

    def finish(self, allowed_extra: tuple[str, ...] = ()) -> None:
        for key in self.table:
            if key not in self.used and key not in allowed_extra:
                allowed = ", ".join(sorted(self.used | set(allowed_extra)))
                raise self.fail(key, f"unknown field; allowed here: {allowed}")


def _bound_text(lo: float | None, hi: float | None, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f" <= {hi:g}"
    return ""


def _set_table(path: Path, where: str, table: dict[str, Any]) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in table.items():
        name = f'{where}."{key}"'
        if not _SET_KEY.match(key):
            raise ScenarioError(f'{path}: {name}: key must be SECTION.KEY in lower case, e.g. "model.tc"')
        if isinstance(value, bool):
            out[key] = "true" if value else "false"
        elif isinstance(value, (int, float)):
            if not math.isfinite(float(value)):
                raise ScenarioError(f"{path}: {name}: must be a finite number, a string or a boolean")
            out[key] = repr(value)
        elif isinstance(value, str) and value and not any(c.isspace() for c in value):
            out[key] = value
        else:
            raise ScenarioError(f"{path}: {name}: must be a number, a boolean or a string without spaces")
    return out


# Timeline fields: name -> (process, key, kind, value type).
_PLANT_NUMBERS = {
    "qd1": ("disturbance.qd1", -QMAX_CM3S, QMAX_CM3S),
    "qd2": ("disturbance.qd2", -QMAX_CM3S, QMAX_CM3S),
    "a1": ("model.a1", 0.0, 100.0),
    "a2": ("model.a2", 0.0, 100.0),
    "a3": ("model.a3", 0.0, 100.0),
}
_PLANT_FAULTS = {
    "level1_fault": ("level1.fault", SENSOR_FAULTS),
    "level2_fault": ("level2.fault", SENSOR_FAULTS),
    "pump_fault": ("pump.fault", PUMP_FAULTS),
}
_PLANT_MAGNITUDES = {
    "level1_fault_magnitude": ("level1.fault_magnitude", -50.0, 50.0),
    "level2_fault_magnitude": ("level2.fault_magnitude", -50.0, 50.0),
    "pump_fault_magnitude": ("pump.fault_magnitude", 0.0, QMAX_CM3S),
    "leak1": ("leak.a1", 0.0, 100.0),
    "leak2": ("leak.a2", 0.0, 100.0),
    "frame_loss": ("bus.loss", 0.0, 1.0),
}
_ACTIONS = (
    "setpoint_cm",
    "algorithm",
    "mode",
    "manual_q_cm3s",
    "reset",
    "kill_plant",
    "command_setpoint_cm",
    "command_reset",
    "stall_controller_s",
    "bus_fault",
    "bus_fault_duration_s",
    "bus_fault_rate_hz",
    "bus_fault_value_cm",
    "bus_fault_id",
    "plant_events",
    "controller_events",
)
TIMELINE_FIELDS = ("t", "note") + tuple(_PLANT_NUMBERS) + tuple(_PLANT_FAULTS) + tuple(_PLANT_MAGNITUDES) + _ACTIONS


def _timeline_entry(
    path: Path, index: int, entry: Any, duration_s: float
) -> tuple[list[Event], str | None, Injection | None]:
    prefix = f"timeline[{index}]."
    if not isinstance(entry, dict):
        raise ScenarioError(f"{path}: timeline[{index}]: must be a table ([[timeline]] with t = ... and an action)")
    r = _Reader(path, entry, prefix)
    t = r.number("t", lo=0.0, required=True)
    if t > duration_s:
        raise r.fail("t", f"{t:g} s is after the end of the run (duration_s = {duration_s:g})")
    note = r._get("note", False)
    if note is not None and not isinstance(note, str):
        raise r.fail("note", f"must be a string (got {note!r})")
    events: list[Event] = []

    def add(process: str, key: str, value: str, kind: str, source: str) -> None:
        events.append(Event(t, process, key, value, kind, prefix + source))

    for name, (key, lo, hi) in _PLANT_NUMBERS.items():
        if name in entry:
            add("plant", key, repr(r.number(name, lo=lo, hi=hi)), "disturbance", name)
    for name, (key, choices) in _PLANT_FAULTS.items():
        if name in entry:
            add("plant", key, r.string(name, choices=choices), "fault", name)
    for name, (key, lo, hi) in _PLANT_MAGNITUDES.items():
        if name in entry:
            add("plant", key, repr(r.number(name, lo=lo, hi=hi)), "fault", name)
    if "setpoint_cm" in entry:
        add("controller", "setpoint.h2", repr(r.number("setpoint_cm", lo=0.0, hi=RIM2_CM)), "setpoint", "setpoint_cm")
    if "algorithm" in entry:
        add("controller", "control.algorithm", r.string("algorithm", choices=ALGORITHMS), "algorithm", "algorithm")
    if "mode" in entry:
        add("controller", "control.mode", r.string("mode", choices=MODES), "mode", "mode")
    if "manual_q_cm3s" in entry:
        q = r.number("manual_q_cm3s", lo=0.0, hi=QMAX_CM3S)
        add("controller", "manual.q", repr(q), "manual", "manual_q_cm3s")
    if r.boolean("reset"):
        add("controller", "supervisor.reset", "1", "reset", "reset")
    if r.boolean("kill_plant"):
        # The plant dies by itself at its own time t, as SIGKILL would kill it (no pump-off, no further frame).
        add("plant", "run.die", "true", "action", "kill_plant")
    if "command_setpoint_cm" in entry:
        # An HMI's TANK_CONTROLLER_CMD, carried out by the controller at its time t through the LCM command path;
        # deliberately not range-limited here: rejecting it is the controller's job.
        value = r.number("command_setpoint_cm", lo=-1000.0, hi=1000.0)
        add("controller", "hmi.setpoint", repr(value), "action", "command_setpoint_cm")
    if r.boolean("command_reset"):
        add("controller", "hmi.reset", "1", "action", "command_reset")
    if "stall_controller_s" in entry:
        stall = r.number("stall_controller_s", lo=0.0, lo_open=True, hi=600.0)
        add("controller", "inject.stall", repr(stall), "fault", "stall_controller_s")
    for process in ("plant", "controller"):
        name = f"{process}_events"
        for key, text in _set_table(path, prefix + name, r.table_of(name)).items():
            # Any other run-time key of that process (e.g. a node added later): the process validates it at start.
            add(process, key, text, "fault", name)
    injection = None
    kind = r.string("bus_fault", choices=BUS_FAULTS) if "bus_fault" in entry else None
    for extra in ("bus_fault_duration_s", "bus_fault_rate_hz", "bus_fault_value_cm", "bus_fault_id"):
        if extra in entry and kind is None:
            raise r.fail(extra, "only with bus_fault")
    if kind is not None:
        injection = Injection(
            kind=kind,
            t=t,
            duration_s=r.number("bus_fault_duration_s", default=10.0, lo=0.0, hi=3600.0),
            rate_hz=r.number("bus_fault_rate_hz", lo=0.0, lo_open=True, hi=1e5)
            if "bus_fault_rate_hz" in entry
            else None,
            value_cm=r.number("bus_fault_value_cm", lo=0.0, hi=50.0) if "bus_fault_value_cm" in entry else None,
            can_id=int(r.number("bus_fault_id", lo=0.0, hi=0x7FF)) if "bus_fault_id" in entry else None,
        )
    r.finish(allowed_extra=TIMELINE_FIELDS)
    if not events and injection is None:
        raise ScenarioError(f"{path}: timeline[{index}]: no action; give one of: {', '.join(TIMELINE_FIELDS[2:])}")
    return events, note, injection


def _expect(path: Path, table: dict[str, Any]) -> Expect:
    r = _Reader(path, table, "expect.")
    reaction = r.string("reaction", choices=REACTIONS)
    raw_bits = r._get("bits", False) or []
    # Names only: a bit another branch adds may not be in this build's .lcm yet; the campaign reports it then.
    if not isinstance(raw_bits, list) or not all(isinstance(b, str) and _BIT_NAME.match(b) for b in raw_bits):
        raise r.fail("bits", f"must be a list of fault bit names like 'LEVEL2_TIMEOUT' (got {raw_bits!r})")

    def opt(key: str, hi: float) -> float | None:
        return r.number(key, lo=0.0, hi=hi) if key in table else None

    out = Expect(
        fault=r.string("fault", default=path.stem),
        where=r.string("where", default=""),
        fault_class=r.string("class", default="other", choices=FAULT_CLASSES),
        ci=bool(r.boolean("ci")),
        reaction=reaction,
        bits=tuple(raw_bits),
        from_s=opt("from_s", 1e6),
        detect_within_s=opt("detect_within_s", 1e6),
        pump_off_within_s=opt("pump_off_within_s", 1e6),
        max_h1_cm=opt("max_h1_cm", 50.0),
        max_h2_cm=opt("max_h2_cm", 50.0),
        max_spilled_cm3=opt("max_spilled_cm3", 1e9),
    )
    r.finish()
    return out


def resolve(name_or_path: str) -> Path:
    """A scenario name from scenarios/ (with or without .toml) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    candidate = SCENARIO_DIR / (name_or_path if name_or_path.endswith(".toml") else name_or_path + ".toml")
    if candidate.exists():
        return candidate
    if p.exists():
        return p
    known = ", ".join(sorted(x.stem for x in SCENARIO_DIR.glob("*.toml")))
    raise ScenarioError(f"{name_or_path}: no such scenario file, nor a name in {SCENARIO_DIR} (known: {known})")


def toml_value(v: Any) -> str:
    """One value of a scenario file as TOML (bool, number, string, array, inline table); TypeError otherwise.
    The scenario writers of the campaign's variants and of the studies lay out the file around it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def load(name_or_path: str) -> Scenario:
    path = resolve(name_or_path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from exc
    return parse(data, path)


def parse(data: dict[str, Any], path: Path) -> Scenario:
    top = _Reader(path, data, "")
    name = top.string("name", default=path.stem)
    description = top.string("description", default="")
    duration = top.number("duration_s", lo=0.0, lo_open=True, required=True)
    profile = top.string("profile", default="native", choices=PROFILES)

    time = _Reader(path, top.table_of("time"), "time.")
    time_mode = time.string("mode", default="lockstep", choices=TIME_MODES)
    scale = time.number("scale", default=1.0, lo=0.0, lo_open=True, hi=1000.0)
    period = time.number("period_s", default=0.01, lo=0.001, hi=1.0)
    time.finish()

    plant = _Reader(path, top.table_of("plant"), "plant.")
    model = plant.string("model", default="nonlinear", choices=PLANT_MODELS)
    h1 = plant.number("h1_init_cm", default=13.60, lo=0.0, hi=RIM1_CM)
    h2 = plant.number("h2_init_cm", default=9.0, lo=0.0, hi=RIM2_CM)
    qp = plant.number("qp_init_cm3s", default=-1.0, lo=0.0, hi=QMAX_CM3S) if "qp_init_cm3s" in plant.table else None
    seed = plant.integer("seed")
    plant_set = _set_table(path, "plant.set", plant.table_of("set"))
    plant.finish()

    ctrl = _Reader(path, top.table_of("controller"), "controller.")
    algorithm = ctrl.string("algorithm", default="pid", choices=ALGORITHMS)
    setpoint = ctrl.number("setpoint_cm", default=9.0, lo=0.0, hi=RIM2_CM)
    ctrl_set = _set_table(path, "controller.set", ctrl.table_of("set"))
    ctrl.finish()
    # profile starts both processes in it: their rig.profile keys, which a set table must not contradict.
    for where, table in (("plant.set", plant_set), ("controller.set", ctrl_set)):
        if profile != "native":
            table.setdefault("rig.profile", profile)
        if table.get("rig.profile", profile) != profile:
            raise ScenarioError(
                f"{path}: {where}: rig.profile = {table['rig.profile']!r} contradicts profile = {profile!r}; "
                "allowed: set the profile once, with the top-level profile key"
            )

    rig_config = _rig_config(path, top.string("rig_config", default=""), profile)

    m = _Reader(path, top.table_of("metrics"), "metrics.")
    settling = m.number("settling_threshold", default=0.02, lo=0.0, lo_open=True, hi=0.5)
    band = m.number("recovery_band_cm", default=0.05, lo=0.0, lo_open=True, hi=RIM2_CM)
    final_window = m.number("final_window_s", default=2.0, lo=0.0, lo_open=True, hi=3600.0)
    limits_raw = m._get("rise_time_limits", False)
    limits = (0.1, 0.9)
    if limits_raw is not None:
        ok = (
            isinstance(limits_raw, list)
            and len(limits_raw) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in limits_raw)
            and 0.0 <= limits_raw[0] < limits_raw[1] <= 1.0
        )
        if not ok:
            raise m.fail("rise_time_limits", f"must be [low, high] with 0 <= low < high <= 1 (got {limits_raw!r})")
        limits = (float(limits_raw[0]), float(limits_raw[1]))
    m.finish()

    raw_timeline = top._get("timeline", False) or []
    if not isinstance(raw_timeline, list):
        raise ScenarioError(f"{path}: timeline: must be an array of tables ([[timeline]] entries)")
    events: list[Event] = []
    notes: list[str] = []
    injection: Injection | None = None
    for i, entry in enumerate(raw_timeline):
        evs, note, inj = _timeline_entry(path, i, entry, duration)
        events.extend(evs)
        if inj is not None:
            if injection is not None:
                raise ScenarioError(f"{path}: timeline[{i}].bus_fault: one bus fault per scenario (one injector)")
            injection = inj
        if note:
            notes.append(f"t = {entry['t']:g} s: {note}")
    expect = _expect(path, top.table_of("expect")) if "expect" in data else None
    top.finish()
    # Stable sort: entries at the same time keep their file order, as the events files require.
    events.sort(key=lambda e: e.t)
    return Scenario(
        name=name,
        path=path,
        description=description,
        duration_s=duration,
        time_mode=time_mode,
        scale=scale,
        period_s=period,
        model=model,
        h1_init_cm=h1,
        h2_init_cm=h2,
        qp_init_cm3s=qp,
        seed=seed,
        plant_set=plant_set,
        algorithm=algorithm,
        setpoint_cm=setpoint,
        controller_set=ctrl_set,
        metrics=MetricsConfig(settling, limits, band, final_window),
        timeline=tuple(events),
        notes=tuple(notes),
        injection=injection,
        expect=expect,
        rig_config=rig_config,
    )


def _rig_config(path: Path, text: str, profile: str) -> Path | None:
    """rig_config = "FILE" (relative to the scenario file): a config both processes load; required by the
    vendor profile (its [vendor] map), and its [rig] profile must be the scenario's."""
    if not text:
        if profile == "vendor":
            raise ScenarioError(
                f'{path}: profile = "vendor" needs rig_config = "FILE": the config `scripts/hil vendor-map` '
                "writes (its [vendor] map), relative to the scenario file"
            )
        return None
    cfg = Path(text) if Path(text).is_absolute() else (path.parent / text)
    parser = configparser.ConfigParser(inline_comment_prefixes=None, interpolation=None)
    try:
        with cfg.open(encoding="utf-8") as f:
            parser.read_file(f)
    except OSError as exc:
        raise ScenarioError(f"{path}: rig_config = {text!r}: cannot read {cfg}: {exc.strerror}") from exc
    except configparser.Error as exc:
        raise ScenarioError(f"{path}: rig_config = {text!r}: not an INI file: {exc}") from exc
    in_file = parser.get("rig", "profile", fallback="native").strip()
    if in_file != profile:
        raise ScenarioError(
            f"{path}: rig_config = {text!r} says rig.profile = {in_file!r} but the scenario's profile is "
            f"{profile!r}; allowed: the same profile in both"
        )
    return cfg.resolve()


def shipped() -> list[Path]:
    """Every scenario file in scenarios/."""
    return sorted(SCENARIO_DIR.glob("*.toml"))
