"""``hil autotune``: the controller's relay autotuner over CAN (docs/autotune.md).

It generates a scenario (plant at rest at the steady state of the H2 asked for, tank-controller in
``control.mode = autotune`` around that setpoint), runs it like ``hil run`` (lockstep on the emulator by
default; realtime is what the real rig needs), reads the result the controller logs when the test ends
(``autotune done: ku=... tu_s=... zn=kp,ki,kd ...``) and writes the gains of one rule as a tank-controller
configuration file: ``tank-controller --config FILE`` reads it, ``hil run --controller-config FILE`` applies it
to any scenario.
"""

from __future__ import annotations

import argparse
import configparser
import math
import os
import re
import signal
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from . import lcmtypes
from .scenario import Scenario, ScenarioError, load

REPO = lcmtypes.REPO
SANDBOX = REPO / "scripts" / "vcan-sandbox"
SANDBOX_TIMEOUT_S = 3600

# Table I of the paper (the rig's defaults in the controller and the plant), for the steady state.
A1, A2, A3 = 14.3, 14.3, 20.0
RULES = ("zn", "tl", "simc")

_DONE = re.compile(r"autotune done: (.*)$")
_FAILED = re.compile(r"autotune ended without a result: (.*)$")


class AutotuneError(RuntimeError):
    """The test did not give a result (the message says why)."""


@dataclass(frozen=True)
class Result:
    values: dict[str, float]  # ku, tu_s, a_cm, ... as logged
    gains: dict[str, tuple[float, float, float]]  # rule -> (kp, ki, kd)


def steady_state(h2_cm: float) -> tuple[float, float]:
    """H1 (cm) and Qp (cm^3/s) holding H2 with the paper's outlets (docs/plant_model.md section 5)."""
    h1 = h2_cm * (1.0 + (A2 / A3) ** 2)
    return h1, A1 * math.sqrt(h1) + A2 * math.sqrt(h2_cm)


def parse_log(text: str) -> Result:
    """The result line of the last relay test in a tank-controller log; AutotuneError when there is none."""
    done = None
    why = None
    for line in text.splitlines():
        m = _DONE.search(line)
        if m:
            done, why = m.group(1), None
            continue
        f = _FAILED.search(line)
        if f:
            done, why = None, f.group(1)
    if why is not None:
        raise AutotuneError(f"the relay test ended without a result: {why}")
    if done is None:
        raise AutotuneError("the controller logged no autotune result (the run ended before the test did)")
    values: dict[str, float] = {}
    gains: dict[str, tuple[float, float, float]] = {}
    for cell in done.split():
        key, _, value = cell.partition("=")
        if key in RULES:
            kp, ki, kd = (float(x) for x in value.split(","))
            gains[key] = (kp, ki, kd)
        else:
            values[key] = float(value)
    for need in ("ku", "tu_s", "zn"):
        if need not in values and need not in gains:
            raise AutotuneError(f"autotune result line lacks '{need}': {done}")
    return Result(values, gains)


def config_keys(result: Result, rule: str) -> dict[str, str]:
    """SECTION.KEY -> value: the PID with the gains of rule."""
    if rule not in result.gains:
        raise AutotuneError(f"rule {rule} gave no gains (SIMC needs a FOPDT estimate: K Ku > 1)")
    kp, ki, kd = result.gains[rule]
    return {"control.algorithm": "pid", "pid.kp": f"{kp:.6g}", "pid.ki": f"{ki:.6g}", "pid.kd": f"{kd:.6g}"}


def write_config(path: Path, keys: dict[str, str], header: list[str]) -> None:
    """An INI file for tank-controller --config."""
    sections: dict[str, list[str]] = {}
    for k, v in keys.items():
        sec, name = k.split(".", 1)
        sections.setdefault(sec, []).append(f"{name} = {v}")
    lines = [f"; {h}" for h in header]
    for sec, rows in sections.items():
        lines += ["", f"[{sec}]", *rows]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def read_config(path: Path) -> dict[str, str]:
    """SECTION.KEY -> value of a tank-controller INI file."""
    cp = configparser.ConfigParser(inline_comment_prefixes=(";", "#"), interpolation=None)
    try:
        with path.open() as f:
            cp.read_file(f)
    except (OSError, configparser.Error) as exc:
        raise ScenarioError(f"{path}: cannot read the controller configuration: {exc}") from None
    return {f"{s}.{k}": v.strip() for s in cp.sections() for k, v in cp.items(s)}


def with_controller_config(s: Scenario, path: Path) -> Scenario:
    """The scenario with the keys of a controller configuration file applied over its [controller] set."""
    keys = read_config(path)
    algorithm = keys.pop("control.algorithm", s.algorithm)
    return replace(s.with_overrides(algorithm=algorithm), controller_set={**s.controller_set, **keys})


def scenario_text(h2_cm: float, duration_s: float, time_mode: str, model: str, sets: dict[str, str]) -> str:
    h1, qp = steady_state(h2_cm)
    ctrl = {"control.mode": "autotune", **sets}
    cells = ", ".join(f'"{k}" = {v}' if _is_number(v) else f'"{k}" = "{v}"' for k, v in ctrl.items())
    plant = ""
    if model == "linear":
        # The paper's design plant with the consistent numerator (docs/paper.md section 5).
        plant = 'set = { "linear.num" = 0.1251 }\n'
    return (
        f"# Generated by hil autotune: relay test around H2 = {h2_cm:g} cm from rest.\n"
        f'name = "autotune_h2_{h2_cm:g}"\n'
        f'description = "relay autotune around H2 = {h2_cm:g} cm ({model} plant)"\n'
        f"duration_s = {duration_s!r}\n\n"
        f'[time]\nmode = "{time_mode}"\nperiod_s = 0.01\n\n'
        f'[plant]\nmodel = "{model}"\nh1_init_cm = {h1!r}\nh2_init_cm = {h2_cm!r}\nqp_init_cm3s = {qp!r}\nseed = 1\n'
        f"{plant}\n"
        f'[controller]\nalgorithm = "pid"\nsetpoint_cm = {h2_cm!r}\nset = {{ {cells} }}\n'
    )


def _is_number(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser], add_run_options: object) -> None:
    p = sub.add_parser(
        "autotune",
        help="relay autotuning over CAN: Ku, Tu, FOPDT and PID gains; writes a controller config",
        description="Runs tank-controller's relay test (control.mode = autotune, docs/autotune.md) around H2 "
        "on the emulator (lockstep by default; --time realtime on the real rig), reads Ku, Tu and the gains "
        "of the ZN, TL and SIMC rules from the controller's log and writes the chosen rule's gains as a "
        "tank-controller configuration file (tank-controller --config, hil run --controller-config).",
    )
    p.add_argument("--h2", type=float, required=True, help="operating point (setpoint) of the test, cm")
    p.add_argument("--out", type=Path, default=None, help="controller config file to write (default: print it)")
    p.add_argument("--rule", choices=RULES, default="zn", help="rule whose gains are written (default: zn)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="controller key for the test, e.g. autotune.hysteresis=0.05 (repeatable)",
    )
    p.add_argument("--results", type=Path, default=None, help="folder of the run (default: results/autotune-...)")
    assert callable(add_run_options)
    add_run_options(p)
    p.set_defaults(duration=None)


def _sets(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or "." not in key or not value:
            raise ScenarioError(f"--set {item}: must be SECTION.KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def _in_sandbox(argv: list[str], results: Path) -> int:
    results.mkdir(parents=True, exist_ok=True)
    stop_file = results / ".stop"
    stop_file.unlink(missing_ok=True)
    inner = [str(REPO / "scripts" / "hil"), *argv, "--results", str(results.resolve()), "--stop-file", str(stop_file)]
    print("hil: no vcan0 on this host: running the test inside scripts/vcan-sandbox", file=sys.stderr)
    proc = subprocess.Popen([str(SANDBOX), "--timeout", str(SANDBOX_TIMEOUT_S), "--", *inner], start_new_session=True)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        stop_file.touch()
        proc.send_signal(signal.SIGTERM)
        return proc.wait()


def _strip(argv: list[str], options: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    skip = False
    for a in argv:
        if skip:
            skip = False
        elif a in options:
            skip = True
        elif not any(a.startswith(o + "=") for o in options):
            out.append(a)
    return out


def main(args: argparse.Namespace, argv: list[str], results: Path) -> int:
    from . import runner

    if not (math.isfinite(args.h2) and 0.5 <= args.h2 <= 19.0):
        raise ScenarioError(f"--h2 {args.h2:g}: must be in 0.5 .. 19 cm (a steady state below the tank-1 rim)")
    sets = _sets(args.set)
    duration = args.duration or 240.0
    # The test must end (result or timeout) inside the run.
    sets.setdefault("autotune.timeout", repr(max(1.0, duration - 5.0)))
    time_mode = args.time_mode or "lockstep"
    model = args.model or "nonlinear"
    if model == "linear" and "autotune.gain" not in sets:
        # The linear plant has no square-root outflows: its gain is num/den0.
        sets["autotune.gain"] = "given"
        sets.setdefault("autotune.process_gain", repr(0.1251 / 0.65295))
    if (
        not args.no_sandbox
        and os.environ.get("TANK_IN_SANDBOX") != "1"
        and not Path("/sys/class/net", args.iface).exists()
    ):
        rc = _in_sandbox(_strip(argv, ("--results", "--stop-file")), results)
        return rc
    results.mkdir(parents=True, exist_ok=True)
    path = results / "autotune_scenario.toml"
    path.write_text(scenario_text(args.h2, duration, time_mode, model, sets))
    s = load(str(path))
    build = (args.build_dir or lcmtypes.default_build_dir()).resolve()
    opts = runner.RunOptions.from_args(args, s, results, build)
    try:
        rc = runner.run(opts)
    except runner.RunError as exc:
        print(f"hil: {exc}", file=sys.stderr)
        return 2
    log = results / "controller.log"
    try:
        result = parse_log(log.read_text(errors="replace"))
        keys = config_keys(result, args.rule)
    except (OSError, AutotuneError) as exc:
        print(f"hil: autotune at H2 = {args.h2:g} cm: {exc} (logs in {results})", file=sys.stderr)
        return 1
    v = result.values
    summary = (
        f"relay Ku = {v['ku']:.4g} cm^3/s per cm, Tu = {v['tu_s']:.4g} s (a = {v.get('a_cm', math.nan):.4g} cm, "
        f"d = {v.get('d_cm3s', math.nan):.4g} cm^3/s, eps = {v.get('eps_cm', math.nan):.3g} cm), "
        f"bias {v.get('bias_cm3s', math.nan):.4g} cm^3/s"
    )
    header = [
        f"hil autotune --h2 {args.h2:g} ({model} plant, {time_mode}): {summary}",
        "rules (Kp, Ki, Kd): " + "; ".join(f"{r} {g[0]:.4g}, {g[1]:.4g}, {g[2]:.4g}" for r, g in result.gains.items()),
        f"written: {args.rule}",
    ]
    if args.out is not None:
        write_config(args.out, keys, header)
        print(f"hil: {summary}; {args.rule} gains written to {args.out}", file=sys.stderr)
    else:
        print("\n".join(f"; {h}" for h in header))
        for k, val in keys.items():
            print(f"{k} = {val}")
    (results / "autotune.txt").write_text("\n".join(header) + "\n")
    return 0 if rc == 0 else rc
