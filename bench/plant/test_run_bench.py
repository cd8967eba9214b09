"""pytest for run_bench.py: its scipy model agrees with the C model it is compared with.

Run by CTest (test plant_model_bench_script, label unit) with BENCH_PLANT_MODEL pointing at the
bench-plant-model executable; without it the C comparison is skipped.
"""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_bench  # noqa: E402


def test_rsqrt_is_c1_odd_and_zero_at_zero() -> None:
    h = run_bench.H_EPS
    assert run_bench.rsqrt(0.0) == 0.0
    for x in (0.3 * h, 2.0 * h, 7.0):
        assert run_bench.rsqrt(-x) == -run_bench.rsqrt(x)
    below, above = run_bench.rsqrt(h * (1 - 1e-12)), math.sqrt(h)
    assert abs(below - above) < 1e-12
    assert abs(run_bench.rsqrt_slope(h * (1 - 1e-12)) - 0.5 / math.sqrt(h)) < 1e-6


def test_staircase_is_deterministic_and_in_range() -> None:
    a = run_bench.staircase(42, 100)
    assert a == run_bench.staircase(42, 100)
    assert all(0.0 <= q < 300.0 for q in a)
    assert a != run_bench.staircase(43, 100)


@pytest.mark.skipif("BENCH_PLANT_MODEL" not in os.environ, reason="BENCH_PLANT_MODEL not set")
def test_scipy_model_matches_c_reference(tmp_path: Path) -> None:
    prefix = tmp_path / "b"
    hours = 0.05  # 180 s: several command steps and overflows of tank 1
    subprocess.run(
        [
            os.environ["BENCH_PLANT_MODEL"],
            "--hours",
            str(hours),
            "--repeat",
            "1",
            "--integrator",
            "adams",
            "--csv",
            str(prefix),
        ],
        check=True,
        capture_output=True,
    )
    with open(f"{prefix}_reference.csv") as f:
        rows = list(csv.DictReader(f))
    # The C staircase is the same LCG: every 5 s row carries the command of the segment that starts there.
    stairs = run_bench.staircase(42, len(rows) // 5)
    for k, q in enumerate(stairs):
        assert float(rows[5 * k + 1]["qc_cm3s"]) == pytest.approx(q, abs=1e-12)
    h1 = np.array([float(r["h1_cm"]) for r in rows])
    h2 = np.array([float(r["h2_cm"]) for r in rows])
    res = run_bench.run_scipy("LSODA", 1e-10, 1e-12, hours, 5.0, 42)
    assert res.events > 0
    n = min(h1.size, res.h1.size)
    assert np.max(np.abs(res.h1[:n] - h1[:n])) < 1e-5
    assert np.max(np.abs(res.h2[:n] - h2[:n])) < 1e-5


def test_help_documents_every_option() -> None:
    out = subprocess.run(
        [sys.executable, str(Path(run_bench.__file__)), "--help"], check=True, capture_output=True, text=True
    ).stdout
    for opt in (
        "--build-dir",
        "--bench",
        "--tank-plant",
        "--period",
        "--hours",
        "--rtol",
        "--atol-cm",
        "--seed",
        "--repeat",
        "--methods",
        "--workdir",
    ):
        assert opt in out


def test_build_dir_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    here = Path(run_bench.__file__).resolve()
    monkeypatch.delenv("TANK_BUILD_DIR", raising=False)
    assert run_bench.build_dir_default(here) == here.parents[2] / "build"
    monkeypatch.setenv("TANK_BUILD_DIR", "/some/build-x")
    assert run_bench.build_dir_default(here) == Path("/some/build-x")


def test_cmds_file_is_the_staircase(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    n = run_bench.write_cmds(path, 0.01, 5.0, 42)  # 36 s: 7 steps and the end row
    lines = path.read_text().splitlines()
    assert lines[0] == "t,q_cmd" and n == len(lines) - 1 == 8
    stairs = run_bench.staircase(42, 7)
    for k, line in enumerate(lines[1:8]):
        t, q = (float(v) for v in line.split(","))
        assert t == pytest.approx(5.0 * k) and q == stairs[k]
    assert float(lines[-1].split(",")[0]) == pytest.approx(36.0)
    n_d = run_bench.write_cmds(path, 0.01, 5.0, 42, dither_period_s=0.01)
    assert n_d == 3601


@pytest.mark.skipif("TANK_PLANT_BIN" not in os.environ, reason="TANK_PLANT_BIN not set")
def test_offline_path_matches_scipy(tmp_path: Path) -> None:
    """The simulate run the benchmark times: its stats line parses and its levels agree with the scipy model."""
    hours = 0.05
    cmds = tmp_path / "c.csv"
    run_bench.write_cmds(cmds, hours, 5.0, 42)
    sim = run_bench.run_simulate(
        Path(os.environ["TANK_PLANT_BIN"]), cmds, tmp_path / "s.csv", "adams", 1e-10, 1e-12, 0.01, 1, "t"
    )
    # Samples between the 5 s steps are interpolated: far fewer CVODE steps than the 18,000 samples.
    assert sim.stats["advances"] == 18000 and 0 < sim.stats["steps"] < 18000
    assert sim.stats["overflow_events"] > 0
    res = run_bench.run_scipy("LSODA", 1e-10, 1e-12, hours, 5.0, 42)
    assert run_bench.max_diff(sim.h1, sim.h2, res.h1, res.h2) < 1e-5
