"""`hil compare --jobs`: concurrent runs (each a `hil run` process), with the stand-in nodes of test_runner.py on
the loopback interface, so it runs on the host. Scheduling, aggregation and Ctrl-C are checked here; that each
run gets a sandbox of its own is cli._compare_in_sandboxes (the vcan e2e tests run the real thing)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hiltools import compare, runner
from hiltools.scenario import load

from .conftest import REPO

SCEN = """
name = "{name}"
description = "compare --jobs test"
duration_s = {duration}
[controller]
setpoint_cm = 9.0
[[timeline]]
t = 1.0
setpoint_cm = 10.0
"""


def scenarios(tmp_path: Path, durations: dict[str, float]) -> list[Path]:
    paths = []
    for name, duration in durations.items():
        p = tmp_path / f"{name}.toml"
        p.write_text(SCEN.format(name=name, duration=duration))
        paths.append(p)
    return paths


def starter(build: Path, log: list[tuple[str, float]]):
    env = dict(os.environ, PYTHONPATH=str(REPO / "scripts"))

    def start(job: compare.Job) -> subprocess.Popen[bytes]:
        log.append((job.label, time.time()))
        job.run_dir.mkdir(parents=True, exist_ok=True)
        with (job.run_dir / compare.RUN_LOG_NAME).open("wb") as f:
            return subprocess.Popen(
                [
                    str(REPO / "scripts" / "hil"),
                    "run",
                    str(job.scenario.path),
                    "--controller",
                    job.scenario.algorithm,
                    "--iface",
                    "lo",
                    "--no-sandbox",
                    "--no-progress",
                    "--build-dir",
                    str(build),
                    "--out",
                    str(job.run_dir),
                    "--grace",
                    "1",
                ],
                stdout=f,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )

    return start


def test_jobs_run_concurrently_longest_first_and_aggregate(
    tmp_path: Path, fake_build: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scs = [load(str(p)) for p in scenarios(tmp_path, {"short": 3.0, "long": 6.0})]
    out = tmp_path / "cmp"
    started: list[tuple[str, float]] = []
    base = runner.RunOptions(scenario=scs[0], out_dir=out, build_dir=fake_build, progress=False)
    rc = compare.compare(scs, out, base, jobs=2, start=starter(fake_build, started))
    err = capsys.readouterr().err
    assert rc == 0, err
    # The longest runs first; two at once: the third starts only when one of the first two has finished.
    assert [label for label, _ in started] == ["long pid", "long fuzzy", "short pid", "short fuzzy"]
    assert started[1][1] - started[0][1] < 1.0
    for sc in ("short", "long"):
        for alg in ("pid", "fuzzy"):
            m = json.loads((out / sc / alg / "metrics.json").read_text())
            assert m["run"]["problems"] == [] and m["periods"] >= 290
            assert m["states"]["missing_periods"] == 0
    # The third run waited for a free slot: it started after the first run finished.
    first_done = min((out / "long" / a / "metrics.json").stat().st_mtime for a in ("pid", "fuzzy"))
    assert started[2][1] > first_done
    # One line per finished run, numbered.
    lines = [x for x in err.splitlines() if x.startswith("hil: [")]
    assert len(lines) == 4 and lines[-1].startswith("hil: [4/4] ") and all(": ok, " in x for x in lines)
    text = (out / "compare.md").read_text()
    assert "## short" in text and "## long" in text
    summary = json.loads((out / "compare.json").read_text())["scenarios"]
    assert set(summary) == {"short", "long"} and all("table" in v for v in summary.values())
    assert (out / "long_compare.png").exists() and (out / "short_compare.png").exists()


DRIVER = """
import sys
from pathlib import Path
sys.path[:0] = [sys.argv[1], sys.argv[2]]
from hiltools import compare, runner
from hiltools.scenario import load
from tests.python.hil.test_compare_jobs import starter
scs = [load(p) for p in sys.argv[5:]]
out, build = Path(sys.argv[3]), Path(sys.argv[4])
base = runner.RunOptions(scenario=scs[0], out_dir=out, build_dir=build, progress=False)
sys.exit(compare.compare(scs, out, base, jobs=2, start=starter(build, [])))
"""


def test_sigint_stops_the_running_jobs_keeps_their_data_and_starts_no_more(tmp_path: Path, fake_build: Path) -> None:
    paths = scenarios(tmp_path, {"a": 60.0, "b": 60.0})
    out = tmp_path / "cmp"
    p = subprocess.Popen(
        [sys.executable, "-c", DRIVER, str(REPO / "scripts"), str(REPO), str(out), str(fake_build), *map(str, paths)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and len(list(out.glob("*/*/run.lcmlog"))) < 2:
        time.sleep(0.2)
    time.sleep(2.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    done = sorted(out.glob("*/*/metrics.json"))
    assert [d.parent.relative_to(out).as_posix() for d in done] == ["a/fuzzy", "a/pid"]
    for d in done:
        m = json.loads(d.read_text())
        assert m["run"]["interrupted"] and m["periods"] > 100
    assert not (out / "b").exists()
    assert not (out / "compare.md").exists()
    assert err.count(": interrupted, ") == 2


def test_native_interface_runs_one_at_a_time(tmp_path: Path, fake_build: Path) -> None:
    paths = scenarios(tmp_path, {"one": 2.0})
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "compare",
            str(paths[0]),
            "--iface",
            "lo",
            "--jobs",
            "2",
            "--no-progress",
            "--build-dir",
            str(fake_build),
            "--out",
            str(tmp_path / "cmp"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(REPO / "scripts")),
    )
    assert r.returncode == 0, r.stderr
    assert "lo is on this host: runs one at a time" in r.stderr
    assert (tmp_path / "cmp" / "compare.md").exists()


def test_default_jobs_is_the_cpu_count_capped_at_4() -> None:
    assert compare.default_jobs() == min(len(os.sched_getaffinity(0)), 4)
    with pytest.raises(SystemExit):
        from hiltools import cli

        cli.parser().parse_args(["compare", "x", "--jobs", "0"])


def test_each_concurrent_run_is_a_hil_run_with_the_comparisons_options(tmp_path: Path) -> None:
    from hiltools import cli

    args = cli.parser().parse_args(
        [
            "compare",
            "paper_step",
            "--duration",
            "20",
            "--model",
            "linear",
            "--stall-timeout",
            "5",
            "--build-dir",
            str(tmp_path),
        ]
    )
    sc = load("paper_step").with_overrides(algorithm="fuzzy", model="linear", duration_s=20.0)
    cmd = cli.run_command(compare.Job(sc, tmp_path / "o" / "paper_step" / "fuzzy"), args)
    assert cmd[:3] == [str(REPO / "scripts" / "hil"), "run", str(sc.path)]
    text = " ".join(cmd)
    for pair in (
        "--controller fuzzy",
        "--model linear",
        "--duration 20.0",
        "--time lockstep",
        f"--out {tmp_path}/o/paper_step/fuzzy",
        "--stall-timeout 5.0",
        f"--build-dir {tmp_path}",
        "--iface vcan0",
    ):
        assert pair in text
    assert "--no-progress" in cmd and "--lcm-url" not in cmd
