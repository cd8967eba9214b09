"""``scripts/hil identify``, ``tune`` and ``loop``: the controller-design commands (docs/tuning.md).

Thin wrappers: the work is in identify.py, tuning.py and loop.py, whose functions the shoot-out and the paper
reproduction call directly. The heavy imports wait until a command runs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

COMMANDS = ("identify", "tune", "loop")


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (got {text})")
    return x


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None


def add_parsers(sub: Any) -> None:
    """Adds the three subcommands to hil's subparsers."""
    p = sub.add_parser(
        "identify",
        help="fit FOPDT and SOPDT models of H2 to a bump test (or any log)",
        description="Fits K e^(-theta s)/(tau1 s + 1) and K e^(-theta s)/((tau1 s + 1)(tau2 s + 1)) to H2 against "
        "the pump command by least squares, with R^2, NRMSE and the residual std; writes model_fopdt.json/.toml, "
        "model_sopdt.json/.toml and identify.png. The data: a .lcmlog (controller status or plant truth), a CSV "
        "(tank-plant simulate's STATES.csv, hil's telemetry.csv, any CSV with t and two named columns), or "
        "--simulate: a bump test run now with tank-plant simulate.",
    )
    p.add_argument("data", nargs="?", type=Path, help=".lcmlog or .csv (omit with --simulate)")
    p.add_argument("--source", choices=("status", "truth"), default="status", help=".lcmlog: which messages")
    p.add_argument("--u", default="q_cmd", help="CSV column of the input (default q_cmd, cm^3/s)")
    p.add_argument("--y", default="h2", help="CSV column of the output (default h2, cm)")
    p.add_argument("--t0", type=_number, default=None, help="use samples from this time (s)")
    p.add_argument("--t1", type=_number, default=None, help="use samples up to this time (s)")
    p.add_argument("--kind", choices=("fopdt", "sopdt", "both"), default="both", help="models to fit (default both)")
    p.add_argument("--out", type=Path, default=Path("."), help="folder for the models and the plot (default .)")
    p.add_argument("--simulate", action="store_true", help="run a bump test on tank-plant simulate first")
    p.add_argument("--h2", type=_positive, default=9.0, help="--simulate: operating point H2 (cm, default 9)")
    p.add_argument("--step", type=_number, default=10.0, help="--simulate: pump step (cm^3/s, default +10)")
    p.add_argument("--t-step", type=_positive, default=10.0, help="--simulate: step time (s, default 10)")
    p.add_argument("--duration", type=_positive, default=150.0, help="--simulate: length (s, default 150)")
    p.add_argument("--set", action="append", default=[], metavar="K=V", help="--simulate: tank-plant key override")
    p.add_argument("--build-dir", type=Path, default=None, help="build tree (default $TANK_BUILD_DIR or build/)")

    p = sub.add_parser(
        "tune",
        help="controller gains from a model by SIMC, lambda, IMC, Z-N, Tyreus-Luyben or Cohen-Coon",
        description="Turns an identified model (hil identify's JSON/TOML) or a linearisation (tank-plant "
        "linearize --json, reduced to FOPDT/SOPDT by Skogestad's half rule) into a tank-controller INI "
        "configuration, and prints the gains in the rule's form and the controller's parallel form.",
    )
    p.add_argument("--model", type=Path, required=True, help="model JSON/TOML or linearisation JSON")
    p.add_argument("--rule", choices=("simc", "lambda", "imc", "zn", "tl", "cc"), required=True)
    p.add_argument(
        "--tau-c", type=_positive, default=None, help="SIMC tau_c or lambda/IMC lambda (s); defaults: docs/tuning.md"
    )
    p.add_argument("--type", choices=("pi", "pid"), default="pid", help="zn, tl, cc: PI or PID (default pid)")
    p.add_argument("--order", type=int, choices=(1, 2), default=None, help="reduce to FOPDT (1) or SOPDT (2)")
    p.add_argument("--ku", type=_positive, default=None, help="zn/tl: ultimate gain (with --tu)")
    p.add_argument("--tu", type=_positive, default=None, help="zn/tl: ultimate period, s (with --ku)")
    p.add_argument("--b", type=_number, default=1.0, help="setpoint weight of P (pid.b, default 1)")
    p.add_argument("--c", type=_number, default=0.0, help="setpoint weight of D (pid.c, default 0)")
    p.add_argument("--deriv", choices=("on_error", "on_measurement"), default="on_measurement")
    p.add_argument("--out", type=Path, default=None, help="write the INI here (default: print it)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")

    p = sub.add_parser(
        "loop",
        help="gain, phase and delay margins, Ms and bandwidth of a controller on the linearised rig",
        description="The sampled loop of the discrete PID (as controller/algorithms/pid.h computes it) with the "
        "linearised plant at --h2 (tank-plant linearize), the pump lag and the sensor delay. For the fuzzy PID: "
        "its rest gains and the corners of the gain box its .fis schedules (tank-controller fuzzy-eval).",
    )
    p.add_argument(
        "--controller",
        action="append",
        required=True,
        metavar="CONFIG|pid|fuzzy",
        help="a tank-controller INI, 'pid' (the defaults: paper Table II) or 'fuzzy' (repeatable)",
    )
    p.add_argument("--h2", type=_positive, required=True, help="operating point H2 (cm)")
    p.add_argument("--sensor-delay", type=_number, default=None, help="override level2.delay (s)")
    p.add_argument("--set", action="append", default=[], metavar="K=V", help="tank-plant key override")
    p.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write bode.png and nyquist.png here")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--build-dir", type=Path, default=None, help="build tree (default $TANK_BUILD_DIR or build/)")


def main(args: argparse.Namespace) -> int:
    from .identify import IdentifyError
    from .loop import LoopError
    from .tuning import TuningError

    try:
        if args.cmd == "identify":
            return _identify(args)
        if args.cmd == "tune":
            return _tune(args)
        return _loop(args)
    except (IdentifyError, TuningError, LoopError) as exc:
        print(f"hil {args.cmd}: {exc}", file=sys.stderr)
        return 2


def _simulate_bump(args: argparse.Namespace, folder: Path) -> Path:
    from . import identify, lcmtypes, loop

    lin = loop.linearize(args.h2, args.build_dir, args.set)
    exe = (args.build_dir or lcmtypes.default_build_dir()).resolve() / "bin" / "tank-plant"
    cmds = folder / "bump_cmds.csv"
    states = folder / "bump_states.csv"
    identify.bump_input_csv(cmds, lin["qp_cm3s"], args.step, args.t_step, args.duration)
    cmd = [str(exe), "simulate", "--input", str(cmds), "--output", str(states)]
    cmd += ["--h1", repr(lin["h1_cm"]), "--h2", repr(args.h2), "--set", f"model.qp_init={lin['qp_cm3s']!r}"]
    for s in args.set:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise identify.IdentifyError(r.stderr.strip() or "tank-plant simulate failed")
    return states


def _identify(args: argparse.Namespace) -> int:
    from . import identify

    args.out.mkdir(parents=True, exist_ok=True)
    if args.simulate:
        path = _simulate_bump(args, args.out)
    elif args.data is None:
        raise identify.IdentifyError("give a .lcmlog or .csv, or --simulate")
    else:
        path = args.data
    data = identify.load(path, args.source, args.u, args.y).window(args.t0, args.t1)
    kinds = ("fopdt", "sopdt") if args.kind == "both" else (args.kind,)
    models = []
    for kind in kinds:
        m = identify.fit(data, kind)
        models.append(m)
        for ext in ("json", "toml"):
            identify.save(m, args.out / f"model_{kind}.{ext}")
        print(identify.summary(m))
    identify.plot(data, models, args.out / "identify.png")
    print(f"hil identify: models and identify.png in {args.out}", file=sys.stderr)
    return 0


def _tune(args: argparse.Namespace) -> int:
    from . import tuning

    model, lin = tuning.load_model(args.model, args.order)
    freq = None
    if lin is not None and args.rule in ("zn", "tl") and args.ku is None:
        # The ultimate point of the full linearisation (pump lag, sensor delay), not of its reduction.
        from . import loop

        tf = lin["tf"]["q_cmd->h2"]
        period = float(lin.get("sample_period_s", 0.01))
        plant = loop.discrete_plant(tf["num"], tf["den"], float(lin.get("sensor_delay_s", 0.0)), period)
        freq = plant.response
    t = tuning.tune(model, args.rule, args.tau_c, args.type, args.ku, args.tu, freq)
    keys = tuning.controller_keys(t, args.b, args.c, args.deriv)
    header = [
        f"scripts/hil tune --rule {args.rule}: {tuning.describe(t)}",
        f"model ({args.model.name}): {model.kind} K = {model.gain_cm_per_cm3s:.5g}, tau1 = {model.tau1_s:.5g} s, "
        f"tau2 = {model.tau2_s:.5g} s, theta = {model.dead_time_s:.5g} s{'; ' + model.note if model.note else ''}",
        f"scenario form: [controller] {tuning.toml_set_line(keys)}",
    ]
    if args.json:
        out: dict[str, Any] = {
            "rule": t.rule,
            "type": t.type,
            "form": t.form,
            "kc": t.kc,
            "ti_s": t.ti_s,
            "td_s": t.td_s,
            "parallel": dict(zip(("kp", "ki", "kd"), t.parallel, strict=True)),
            "params": t.params,
            "model": model.to_dict(),
            "keys": keys,
        }
        print(json.dumps(out, indent=2))
    else:
        print("\n".join(header))
    if args.out is not None:
        tuning.write_config(args.out, keys, header)
        print(f"hil tune: controller configuration in {args.out}", file=sys.stderr)
    elif not args.json:
        print(tuning.config_text(keys, []).strip())
    return 0


def _loop(args: argparse.Namespace) -> int:
    from . import loop, tuning

    lin = loop.linearize(args.h2, args.build_dir, args.set)
    delay = float(lin.get("sensor_delay_s", 0.0)) if args.sensor_delay is None else args.sensor_delay
    if delay < 0:
        raise loop.LoopError(f"--sensor-delay {delay:g}: must be >= 0")
    tf = lin["tf"]["q_cmd->h2"]
    results = []
    fuzzy_info: dict[str, Any] = {}
    plant = None
    for name in args.controller:
        if name == "pid":
            keys: dict[str, str] = {}
            pids = [loop.pid_from_keys("pid (Table II)", keys)]
        elif name == "fuzzy":
            keys = {}
            pids, fuzzy_info = loop.fuzzy_pids(keys, args.build_dir)
        else:
            path = Path(name)
            if not path.is_file():
                raise loop.LoopError(f"--controller {name}: not 'pid', 'fuzzy' or a configuration file")
            keys = tuning.read_config(path)
            if keys.get("control.algorithm") == "fuzzy":
                pids, fuzzy_info = loop.fuzzy_pids(keys, args.build_dir)
            else:
                pids = [loop.pid_from_keys(path.stem, keys)]
        for c in pids:
            plant = loop.discrete_plant(tf["num"], tf["den"], delay, c.h_s)
            results.append((c, loop.analyse(c, plant)))
    title = f"H2 = {args.h2:g} cm, sensor delay {delay:g} s"
    if args.json:
        print(loop.to_json(results, {"h2_cm": args.h2, "sensor_delay_s": delay, "fuzzy": fuzzy_info}))
    else:
        print(f"Loop on the linearised rig at {title} (q_cmd -> H2 DC gain {lin['dc_gain_h2_cm_per_cm3s']:.4g}):")
        print(loop.table(results))
        if fuzzy_info:
            print(
                f"fuzzy gains from {fuzzy_info['fis']} over {fuzzy_info['points']} points: rest {fuzzy_info['rest']}, "
                f"min {fuzzy_info['min']}, max {fuzzy_info['max']}"
            )
        print("GM: gain margin, PM: phase margin, DM: delay margin PM/wc, wB: |S| = 1/sqrt(2) (rad/s)")
    if args.plot is not None and plant is not None:
        paths = loop.plot(results, plant, args.plot, title)
        print(f"hil loop: {', '.join(str(p) for p in paths)}", file=sys.stderr)
    return 0
