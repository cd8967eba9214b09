"""The ``scripts/hil`` command line: run, compare, analyze, live, check (docs/experiments.md)."""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import autotune, calibrate, campaign, commission, design_cli, lcmtypes, shootout, study_exec, vendor
from .scenario import ALGORITHMS, PLANT_MODELS, TIME_MODES, Scenario, ScenarioError, load, shipped

if TYPE_CHECKING:
    from . import compare, runner

REPO = lcmtypes.REPO
SANDBOX = REPO / "scripts" / "vcan-sandbox"
SANDBOX_TIMEOUT_S = 3600


def _timestamp() -> str:
    return _dt.datetime.now().strftime("%Y%m%d-%H%M%S")


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (got {text})")
    return x


def _jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if not 1 <= n <= 64:
        raise argparse.ArgumentTypeError(f"must be 1 to 64 (got {text})")
    return n


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--build-dir",
        type=Path,
        default=None,
        help="build tree with bin/tank-plant, bin/tank-controller and lcmtypes/python "
        "(default: $TANK_BUILD_DIR or build/)",
    )
    p.add_argument(
        "--model", choices=PLANT_MODELS, default=None, help="plant model, overriding the scenario's plant.model"
    )
    p.add_argument(
        "--time",
        choices=TIME_MODES,
        default=None,
        dest="time_mode",
        help="time mode, overriding the scenario's time.mode",
    )
    p.add_argument(
        "--duration",
        type=_positive,
        default=None,
        help="run length in controller time, s, overriding the scenario's duration_s",
    )
    p.add_argument("--iface", default="vcan0", help="CAN interface both processes use (default: vcan0)")
    p.add_argument(
        "--lcm-url",
        default=None,
        help="LCM URL for the run (default: a private udpm port, so parallel runs do not mix)",
    )
    p.add_argument(
        "--stall-timeout",
        type=_positive,
        default=20.0,
        help="abort when the controller's telemetry makes no progress for this many wall seconds (default: 20)",
    )
    p.add_argument(
        "--grace",
        type=_positive,
        default=3.0,
        help="seconds a process gets to exit after SIGTERM before SIGKILL (default: 3)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="write telemetry.csv, metrics.json and report.md but no PNG plots (batch runs: matplotlib's "
        "import and the drawing are most of a short run's analysis time)",
    )
    p.add_argument(
        "--stop-file",
        type=Path,
        default=None,
        help="stop cleanly (as on Ctrl-C) as soon as this file exists; hil uses it to stop a run "
        "inside the sandbox, and scripts may use it too",
    )
    p.add_argument(
        "--no-sandbox",
        action="store_true",
        help="never re-run inside scripts/vcan-sandbox, even when the interface is missing",
    )


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="scripts/hil",
        description="Hardware-in-the-loop experiments on the coupled-tank rig: run scenarios over CAN, record LCM "
        "and the bus, compute step/disturbance metrics, compare PID and fuzzy PID with the paper.",
    )
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "run",
        help="run one scenario with one controller and analyse it",
        description="Runs tank-plant and tank-controller on the CAN bus (inside scripts/vcan-sandbox "
        "when the interface is missing), records LCM and the bus, and writes "
        "telemetry.csv, metrics.json, plots and report.md.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="name in scenarios/ (e.g. paper_step) or a TOML file path")
    p.add_argument(
        "--controller",
        choices=ALGORITHMS,
        default=None,
        help="controller algorithm (default: the scenario's controller.algorithm)",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="output folder (default: results/<scenario>-<controller>-<timestamp>/)"
    )
    p.add_argument(
        "--controller-config",
        type=Path,
        default=None,
        metavar="FILE",
        help="tank-controller INI (e.g. written by hil autotune) applied over the scenario's [controller] set",
    )
    p.add_argument(
        "--sil",
        action="store_true",
        help="software in the loop: run build/bin/tank-sil (controller and plant in one process, in-memory bus, "
        "lockstep) instead of the two processes on CAN; no sandbox needed (docs/sil.md)",
    )
    _add_run_options(p)

    p = sub.add_parser(
        "compare",
        help="run PID and fuzzy PID on the same scenario(s), compare with the paper",
        description="Runs each scenario with both controllers and writes compare.md, compare.json "
        "and overlay plots (the paper's Fig. 9/10), printing a Table III beside the "
        "paper's figures.",
    )
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="one or more scenario names or TOML paths")
    p.add_argument(
        "--out", type=Path, default=None, help="output folder (default: results/compare-<scenario>-<timestamp>/)"
    )
    p.add_argument(
        "--jobs",
        "-j",
        type=_jobs,
        default=None,
        help="runs at once, each in a scripts/vcan-sandbox of its own (default: the number of CPUs, "
        "at most 4); where the host has the CAN interface itself, runs go one at a time, since "
        "concurrent runs would hear each other on it",
    )
    p.add_argument(
        "--sil",
        action="store_true",
        help="software in the loop: run build/bin/tank-sil (controller and plant in one process, in-memory bus, "
        "lockstep) instead of the two processes on CAN; no sandbox needed (docs/sil.md)",
    )
    _add_run_options(p)

    p = sub.add_parser(
        "analyze",
        help="metrics and plots from a recorded .lcmlog (HIL or the real rig)",
        description="Computes the same telemetry.csv, metrics.json, plots and report.md from an "
        "LCM log. Without plant truth (the real rig) the truth columns stay empty.",
    )
    p.add_argument("log", type=Path, metavar="LOG", help="an LCM event log (.lcmlog)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: LOG's folder/analysis-<name>/)")
    p.add_argument(
        "--scenario",
        default=None,
        help="the scenario the log was recorded with: gives disturbance times and metric settings",
    )
    p.add_argument("--build-dir", type=Path, default=None, help="build tree with lcmtypes/python (optional)")

    p = sub.add_parser(
        "live",
        help="live view of levels, setpoint, pump flow and state from LCM",
        description="A matplotlib window when DISPLAY is set, else (or with --tui) a terminal dashboard.",
    )
    p.add_argument("--lcm-url", default=None, help="LCM URL to listen on (default: LCM's default)")
    p.add_argument("--tui", action="store_true", help="terminal dashboard even when a display is available")
    p.add_argument("--seconds", type=_positive, default=None, help="stop after this many seconds (default: never)")

    p = sub.add_parser(
        "check",
        help="validate scenario files and show what they translate into",
        description="Parses scenario files (default: all in scenarios/) and prints the events "
        "files and command-line overrides each gives.",
    )
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="names or paths (default: all shipped)")
    p.add_argument("--quiet", action="store_true", help="only report errors")
    design_cli.add_parsers(sub)
    autotune.add_parser(sub, _add_run_options)
    shootout.add_parser(sub, _add_run_options)
    campaign.add_parser(sub, _add_run_options)
    study_exec.add_parser(sub)
    calibrate.add_parser(sub)
    commission.add_parser(sub)
    vendor.add_parser(sub)
    return ap


def _needs_sandbox(args: argparse.Namespace) -> bool:
    return (
        not getattr(args, "sil", False)
        and not args.no_sandbox
        and os.environ.get("TANK_IN_SANDBOX") != "1"
        and not Path("/sys/class/net", args.iface).exists()
    )


def _reexec_in_sandbox(argv: list[str], out: Path) -> int:
    """Runs this same command inside scripts/vcan-sandbox; Ctrl-C asks the inner run to stop via a stop file."""
    out.mkdir(parents=True, exist_ok=True)
    stop_file = out / ".stop"
    stop_file.unlink(missing_ok=True)
    inner = [str(REPO / "scripts" / "hil")] + argv + ["--out", str(out.resolve()), "--stop-file", str(stop_file)]
    cmd = [str(SANDBOX), "--timeout", str(SANDBOX_TIMEOUT_S), "--", *inner]
    print(
        "hil: no vcan0 on this host: running everything (processes, recorder, bus) inside scripts/vcan-sandbox",
        file=sys.stderr,
    )
    # A session of its own: the terminal's Ctrl-C reaches only us, and we stop the inner run cleanly.
    proc = subprocess.Popen(cmd, start_new_session=True)
    stopping = False

    def on_term(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, on_term)
    while True:
        try:
            rc = proc.wait()
            break
        except KeyboardInterrupt:
            if not stopping:
                print(
                    "hil: stopping the run inside the sandbox (once more to stop the sandbox at once)", file=sys.stderr
                )
                stop_file.touch()
                stopping = True
            else:
                proc.send_signal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, old_term)
    stop_file.unlink(missing_ok=True)
    return rc


def _strip_out(argv: list[str]) -> list[str]:
    out: list[str] = []
    skip = False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in ("--out", "--stop-file"):
            skip = True
            continue
        if a.startswith("--out=") or a.startswith("--stop-file="):
            continue
        out.append(a)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    try:
        if args.cmd == "check":
            return _check(args)
        if args.cmd == "live":
            from . import live

            return live.run(args.lcm_url, args.tui, args.seconds)
        if args.cmd == "analyze":
            return _analyze(args)
        if args.cmd in design_cli.COMMANDS:
            return design_cli.main(args)
        if args.cmd == "autotune":
            results = args.results or REPO / "results" / f"autotune-h2-{args.h2:g}-{_timestamp()}"
            return autotune.main(args, argv, results)
        if args.cmd == "shootout":
            return _shootout(args, argv)
        if args.cmd == "campaign":
            return _campaign(args, argv)
        if args.cmd == "sweep":
            return study_exec.main(args)
        if args.cmd == "calibrate":
            return calibrate.main(args)
        if args.cmd == "commission":
            return commission.main(args)
        if args.cmd == "vendor-map":
            return vendor.main(args)
        return _run_or_compare(args, argv)
    except ScenarioError as exc:
        print(f"hil: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hil: interrupted", file=sys.stderr)
        return 130


def _run_or_compare(args: argparse.Namespace, argv: list[str]) -> int:
    from . import runner

    names = [args.scenario] if args.cmd == "run" else args.scenarios
    scenarios = [
        load(n).with_overrides(
            algorithm=getattr(args, "controller", None),
            model=args.model,
            time_mode=args.time_mode,
            duration_s=args.duration,
        )
        for n in names
    ]
    if getattr(args, "controller_config", None) is not None:
        scenarios = [autotune.with_controller_config(x, args.controller_config) for x in scenarios]
    first = scenarios[0]
    if args.out is not None:
        out = args.out
    elif args.cmd == "run":
        out = REPO / "results" / f"{first.name}-{first.algorithm}-{_timestamp()}"
    else:
        out = REPO / "results" / f"compare-{'+'.join(s.name for s in scenarios)}-{_timestamp()}"
    jobs = 1
    if args.cmd == "compare":
        from . import compare

        # SIL runs take a fraction of a second each: one after another, in this process.
        jobs = 1 if args.sil else min(args.jobs or compare.default_jobs(), 2 * len(scenarios))
    build = (args.build_dir or lcmtypes.default_build_dir()).resolve()
    opts = runner.RunOptions.from_args(args, first, out, build)
    if _needs_sandbox(args):
        if jobs > 1:
            return _compare_in_sandboxes(args, scenarios, out, jobs, opts)
        return _reexec_in_sandbox(_strip_out(argv), out)
    if jobs > 1 and os.environ.get("TANK_IN_SANDBOX") != "1":
        print(
            f"hil: {args.iface} is on this host: runs one at a time (concurrent runs would hear each other "
            f"on {args.iface})",
            file=sys.stderr,
        )
    try:
        if args.cmd == "run":
            rc = runner.run(opts)
            print(f"hil: results in {out}" + ("" if rc == 0 else f" (exit status {rc})"), file=sys.stderr)
            return rc
        from . import compare

        return compare.compare(scenarios, out, opts)
    except runner.RunError as exc:
        print(f"hil: {exc}", file=sys.stderr)
        return 2


def sandboxed_start(args: argparse.Namespace) -> Callable[[Any], subprocess.Popen[bytes]]:
    """How a parallel run starts one job: a ``hil run`` in a sandbox of its own, its output in the run's log."""
    from . import compare

    def start(job: compare.Job) -> subprocess.Popen[bytes]:
        job.run_dir.mkdir(parents=True, exist_ok=True)
        with (job.run_dir / compare.RUN_LOG_NAME).open("wb") as log:
            # A session of its own: Ctrl-C reaches only us, and run_parallel passes it on once per press.
            return subprocess.Popen(
                run_command(job, args),
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )

    return start


def run_command(job: compare.Job, args: argparse.Namespace) -> list[str]:
    """The ``hil run`` of one comparison run, with the comparison's options (it finds its sandbox itself)."""
    s = job.scenario
    cmd = [
        str(REPO / "scripts" / "hil"),
        "run",
        str(s.path),
        "--controller",
        s.algorithm,
        "--model",
        s.model,
        "--time",
        s.time_mode,
        "--duration",
        repr(s.duration_s),
        "--out",
        str(job.run_dir.resolve()),
        "--iface",
        args.iface,
        "--stall-timeout",
        repr(args.stall_timeout),
        "--grace",
        repr(args.grace),
        "--no-progress",
    ]
    if args.build_dir is not None:
        cmd += ["--build-dir", str(args.build_dir.resolve())]
    if args.lcm_url is not None:
        cmd += ["--lcm-url", args.lcm_url]
    return cmd


def _compare_in_sandboxes(
    args: argparse.Namespace, scenarios: list[Scenario], out: Path, jobs: int, base: runner.RunOptions
) -> int:
    """hil compare with up to jobs runs at once, each a ``hil run`` in a sandbox of its own (own vcan0, own
    network: they cannot hear each other); the host aggregates their folders into compare.md."""
    from . import compare

    print(
        f"hil: no {args.iface} on this host: {2 * len(scenarios)} runs, up to {jobs} at once, each inside a "
        f"scripts/vcan-sandbox of its own (own bus and network)",
        file=sys.stderr,
    )

    return compare.compare(scenarios, out, base, jobs=jobs, start=sandboxed_start(args))


def _shootout(args: argparse.Namespace, argv: list[str]) -> int:
    """hil shootout: identification on the host, then the runs like hil compare, then shootout.md."""
    from . import compare, identify, runner

    try:
        plants, specs, keys = shootout.parse_selection(args)
    except ValueError as exc:
        print(f"hil shootout: {exc}", file=sys.stderr)
        return 2
    if args.model is not None or args.time_mode is not None or args.duration is not None:
        print(
            "hil shootout: --model, --time and --duration do not apply (the shoot-out's scenarios fix them; "
            "choose plants with --plant)",
            file=sys.stderr,
        )
        return 2
    if args.jobs is not None and not 1 <= args.jobs <= 64:
        print(f"hil shootout: --jobs must be 1 to 64 (got {args.jobs})", file=sys.stderr)
        return 2
    out = args.out or REPO / "results" / f"shootout-{_timestamp()}"
    jobs = 1 if args.sil else args.jobs or compare.default_jobs()
    if _needs_sandbox(args) and jobs == 1:
        return _reexec_in_sandbox(_strip_out(argv), out)
    build = (args.build_dir or lcmtypes.default_build_dir()).resolve()
    try:
        model = shootout.identify_rig(build, out / "identification")
    except identify.IdentifyError as exc:
        print(f"hil shootout: identification: {exc}", file=sys.stderr)
        return 2
    ctrls = [c for c in shootout.controllers(model) if c.key in keys]
    plan = shootout.make_plan(out, plants, specs, ctrls)
    todo = [compare.Job(sc, run_dir) for sc, run_dir in plan.runs.values()]
    if args.resume:
        todo = [j for j in todo if not (j.run_dir / "metrics.json").exists()]
        print(f"hil shootout: --resume: {len(todo)} of {len(plan.runs)} runs still to do", file=sys.stderr)
    print(f"hil shootout: {shootout.model_summary(model)}", file=sys.stderr)
    base = runner.RunOptions.from_args(args, next(iter(plan.runs.values()))[0], out, build)
    if _needs_sandbox(args):
        print(
            f"hil shootout: no {args.iface} on this host: {len(todo)} runs, up to {jobs} at once, each inside a "
            "scripts/vcan-sandbox of its own",
            file=sys.stderr,
        )
        status = compare.run_parallel(todo, jobs, sandboxed_start(args), args.stop_file)
    else:
        try:
            status = compare.run_serial(todo, base)
        except runner.RunError as exc:
            print(f"hil: {exc}", file=sys.stderr)
            return 2
    rc = compare.summarise(status)
    if rc == runner.EXIT_INTERRUPTED:
        return rc
    shootout.aggregate(plan, shootout.model_summary(model))
    if args.docs_img is not None:
        for png in shootout.copy_figures(out, args.docs_img):
            print(f"hil shootout: figure {png}", file=sys.stderr)
    return rc


def _campaign(args: argparse.Namespace, argv: list[str]) -> int:
    """hil campaign: the fault scenarios (in sandboxes where there is no vcan0), then the table."""
    from . import compare, runner

    if args.model is not None or args.time_mode is not None or args.duration is not None:
        print(
            "hil campaign: --model, --time and --duration do not apply (each row's scenario fixes them)",
            file=sys.stderr,
        )
        return 2
    if args.jobs is not None and not 1 <= args.jobs <= 64:
        print(f"hil campaign: --jobs must be 1 to 64 (got {args.jobs})", file=sys.stderr)
        return 2
    out = args.out or REPO / "results" / f"campaign-{_timestamp()}"
    try:
        scenarios = campaign.plan(args, out)
        if args.evaluate_only:
            return campaign.finish(scenarios, out, args.write_docs)
        jobs = min(args.jobs or compare.default_jobs(), len(scenarios))
        if _needs_sandbox(args) and jobs == 1:
            return _reexec_in_sandbox(_strip_out(argv), out)
        todo = [compare.Job(s, out / s.name) for s in scenarios]
        build = (args.build_dir or lcmtypes.default_build_dir()).resolve()
        if _needs_sandbox(args):
            print(
                f"hil campaign: no {args.iface} on this host: {len(todo)} runs, up to {jobs} at once, each inside a "
                "scripts/vcan-sandbox of its own",
                file=sys.stderr,
            )
            status = compare.run_parallel(todo, jobs, sandboxed_start(args), args.stop_file)
        else:
            status = compare.run_serial(todo, runner.RunOptions.from_args(args, scenarios[0], out, build))
        if compare.summarise(status) == runner.EXIT_INTERRUPTED:
            return runner.EXIT_INTERRUPTED
        return campaign.finish(scenarios, out, args.write_docs)
    except campaign.CampaignError as exc:
        print(f"hil campaign: {exc}", file=sys.stderr)
        return 2
    except runner.RunError as exc:
        print(f"hil: {exc}", file=sys.stderr)
        return 2


def _analyze(args: argparse.Namespace) -> int:
    from . import report, telemetry

    if not args.log.is_file():
        print(f"hil: {args.log}: no such file", file=sys.stderr)
        return 2
    scenario = load(args.scenario) if args.scenario else None
    out = args.out or args.log.resolve().parent / f"analysis-{args.log.stem}"
    try:
        tel = telemetry.read_log(args.log, args.build_dir)
    except (ValueError, OSError) as exc:
        print(f"hil: {args.log}: {exc}", file=sys.stderr)
        return 1
    title = f"Analysis of {args.log.name}"
    result = report.write_outputs(tel, scenario, out, {"log": str(args.log), "files": {}}, title)
    print(
        f"hil: {len(result['steps'])} step(s), {len(result['disturbances'])} disturbance(s); results in {out}",
        file=sys.stderr,
    )
    return 0


def _check(args: argparse.Namespace) -> int:
    paths = args.scenarios or [str(p) for p in shipped()]
    bad = 0
    for name in paths:
        try:
            s = load(name)
        except ScenarioError as exc:
            print(f"hil: {exc}", file=sys.stderr)
            bad += 1
            continue
        if args.quiet:
            continue
        print(
            f"{s.path}: ok: {s.name}, {s.duration_s:g} s, {s.time_mode}, {s.model} plant, {s.algorithm}, "
            f"{len(s.timeline)} event(s)"
        )
        for process in ("plant", "controller"):
            if s.events_for(process):
                print("  " + s.events_file_text(process).replace("\n", "\n  ").rstrip())
        if s.injection is not None:
            print(f"  injector: tank-bus inject {' '.join(s.injection.args(s.period_s))}")
    return 1 if bad else 0
