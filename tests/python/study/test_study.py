"""hil sweep (hiltools.study, study_run, study_exec, study_report): study files, sampling, runs, executors.

The runs are SIL (tank-sil on the host), short (20 s of plant time), so the whole file takes well under a minute.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hiltools import lcmtypes, study, study_exec, study_report, study_run, telemetry

REPO = Path(__file__).resolve().parents[3]
# A study head with 4 samples, for the bad-distribution cases.
SR = 'scenario = "paper_step"\n[sampling]\nruns = 4\n[parameters]\n"plant.model.a1" = '
HIL = REPO / "scripts" / "hil"


def write(tmp: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


SMALL = """
name = "small"
scenario = "paper_step"
seed = 7
[sampling]
method = "lhs"
runs = {runs}
[variants.pid]
"controller.control.algorithm" = "pid"
[variants.simc]
"controller.control.algorithm" = "pid"
"controller.pid.kp" = 72.86
"controller.pid.ki" = 7.714
"controller.pid.kd" = 148.9
"controller.pid.b" = 0.5
"controller.pid.deriv" = "on_measurement"
[parameters]
"scenario.duration_s" = 20.0
"plant.model.a1" = {{ dist = "uniform", rel = 0.2 }}
"plant.pump_gain" = {{ dist = "normal", mean = 1.0, std = 0.1, low = 0.8, high = 1.2 }}
"""


@pytest.fixture(scope="module")
def small_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write(tmp_path_factory.mktemp("study"), SMALL.format(runs=5))


# ---- study files, grids and sampling --------------------------------------------------------------------------


def test_grid_is_the_product_of_its_axes(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        """
scenario = "paper_step"
[parameters]
"controller.pid.kp" = { grid = [60.0, 80.0] }
"scenario.operating_point_cm" = { dist = "grid", start = 4.0, stop = 8.0, num = 3 }
"plant.model.tc" = { dist = "grid", start = 0.5, stop = 1.5, step = 0.5 }
""",
    )
    st = study.load(p)
    assert st.sampler == "grid" and st.samples == 1
    runs = study.plan(st).runs
    assert len(runs) == 2 * 3 * 3
    assert [r.params["controller.pid.kp"] for r in runs[:9]] == [60.0] * 9
    assert sorted({r.params["scenario.operating_point_cm"] for r in runs}) == [4.0, 6.0, 8.0]
    assert sorted({r.params["plant.model.tc"] for r in runs}) == [0.5, 1.0, 1.5]
    # The operating point is the steady state of the run's plant, and the scenario's step moves with it.
    r = next(r for r in runs if r.params["scenario.operating_point_cm"] == 4.0)
    assert r.scenario.h2_init_cm == 4.0 and r.scenario.setpoint_cm == 4.0
    assert math.isclose(r.scenario.h1_init_cm, 4.0 * (1 + (14.3 / 20.0) ** 2), rel_tol=1e-9)
    assert [e.value for e in r.scenario.timeline if e.key == "setpoint.h2"] == ["5.0"]


def _study(tmp: Path, spec: str, runs: int = 256, method: str = "lhs", seed: int = 1) -> study.Study:
    return study.load(
        write(
            tmp,
            f"""
scenario = "paper_step"
seed = {seed}
[sampling]
method = "{method}"
runs = {runs}
[parameters]
{spec}
""",
        )
    )


def test_uniform_rel_and_bounds(tmp_path: Path) -> None:
    st = _study(
        tmp_path,
        '"plant.model.a1" = { dist = "uniform", rel = 0.2 }\n'
        '"plant.model.a2" = { dist = "uniform", low = 10, high = 12 }',
    )
    pts = study.points(st)
    a1 = np.array([p["plant.model.a1"] for p in pts])
    a2 = np.array([p["plant.model.a2"] for p in pts])
    assert a1.min() >= 14.3 * 0.8 and a1.max() <= 14.3 * 1.2
    assert a2.min() >= 10 and a2.max() <= 12
    # Latin hypercube: exactly one point in each of the n strata of each dimension.
    for x, lo, hi in ((a1, 14.3 * 0.8, 14.3 * 1.2), (a2, 10.0, 12.0)):
        strata = np.floor((x - lo) / (hi - lo) * len(x)).astype(int)
        assert sorted(strata) == list(range(len(x)))


def test_normal_truncated_and_lognormal(tmp_path: Path) -> None:
    st = _study(
        tmp_path,
        '"plant.model.tc" = { dist = "normal", mean = 1.0, std = 0.2, low = 0.7 }\n'
        '"plant.model.a3" = { dist = "lognormal", sigma = 0.1 }',
        runs=512,
    )
    pts = study.points(st)
    tc = np.array([p["plant.model.tc"] for p in pts])
    a3 = np.array([p["plant.model.a3"] for p in pts])
    assert tc.min() >= 0.7 and abs(np.median(tc) - 1.02) < 0.03  # truncated below: the median moves up a little
    assert abs(np.median(a3) - 20.0) < 0.3 and abs(np.std(np.log(a3)) - 0.1) < 0.01  # median = nominal a3


def test_choice_follows_its_weights(tmp_path: Path) -> None:
    st = _study(
        tmp_path,
        '"controller.control.algorithm" = { dist = "choice", values = ["pid", "fuzzy"], weights = [3, 1] }',
        runs=400,
    )
    vals = [p["controller.control.algorithm"] for p in study.points(st)]
    assert vals.count("pid") == 300 and vals.count("fuzzy") == 100  # LHS strata: exact proportions


def test_sobol_needs_a_power_of_two(tmp_path: Path) -> None:
    st = _study(tmp_path, '"plant.model.a1" = { dist = "uniform", rel = 0.2 }', runs=256, method="sobol")
    assert len(study.points(st)) == 256
    with pytest.raises(study.StudyError, match=r"powers of two.*1000 is not one; use 512 or 1024"):
        _study(tmp_path, '"plant.model.a1" = { dist = "uniform", rel = 0.2 }', runs=1000, method="sobol")


def test_the_seed_makes_the_samples(tmp_path: Path) -> None:
    spec = (
        '"plant.model.a1" = { dist = "uniform", rel = 0.2 }\n'
        '"plant.model.tc" = { dist = "normal", mean = 1, std = 0.1 }'
    )
    a = study.points(_study(tmp_path, spec, runs=16, seed=5))
    b = study.points(_study(tmp_path, spec, runs=16, seed=5))
    c = study.points(_study(tmp_path, spec, runs=16, seed=6))
    assert a == b and a != c
    for method in ("lhs", "sobol"):
        x = study.plan(_study(tmp_path, spec, runs=16, method=method, seed=5))
        y = study.plan(_study(tmp_path, spec, runs=16, method=method, seed=5))
        assert [r.key for r in x.runs] == [r.key for r in y.runs]


def test_pump_gain_scales_the_plant_flows(tmp_path: Path) -> None:
    data, gain = study.apply(
        {"plant": {"set": {"model.a1": 10.0}}, "timeline": [{"t": 1.0, "qd2": -20.0}]}, {"plant.pump_gain": 1.25}
    )
    assert gain == 1.25
    sets = data["plant"]["set"]
    assert sets["model.a1"] == 8.0 and sets["model.area1"] == 32.0 / 1.25 and sets["disturbance.qd2"] == 0.0
    assert data["timeline"][0]["qd2"] == -16.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('scenario = "paper_step"\nrunz = 3\n', r"runz: unknown field; allowed: name, description, scenario"),
        ('scenario = "no_such"\n', r"scenario: .*no such scenario file"),
        (
            'scenario = "paper_step"\n[parameters]\n"plant.model.a9" = 1.0\n',
            r"'model.a9' is not a plant key \(did you mean",
        ),
        (
            'scenario = "paper_step"\n[parameters]\n"pump.gain" = 1.0\n',
            r"unknown parameter; allowed: plant.SECTION.KEY",
        ),
        ('scenario = "paper_step"\n[parameters]\n"plant.time.period" = 0.02\n', r"belong to the runner"),
        (
            SR + '{ dist = "uniform", low = 5, high = 2 }\n',
            r'parameters."plant.model.a1": needs high > low \(got low = 5, high = 2\)',
        ),
        (
            SR + '{ dist = "normal", mean = 5, std = -1 }\n',
            r"needs a standard deviation > 0",
        ),
        (
            SR + '{ dist = "gamma", k = 1 }\n',
            r"dist: 'gamma' is not allowed; allowed: uniform, normal, lognormal, choice, grid",
        ),
        (
            SR + '{ dist = "uniform", lo = 1, high = 2 }\n',
            r"a1\".lo: unknown field for dist = uniform; allowed: low, high, rel",
        ),
        (
            SR + '{ dist = "uniform", low = -5, high = 2 }\n',
            r"outside the key's range 0 .. 1000",
        ),
        (
            'scenario = "paper_step"\n[parameters]\n"plant.model.a1" = { dist = "uniform", rel = 0.2 }\n',
            r"sampling.runs: must be an integer >= 1",
        ),
        (
            'scenario = "paper_step"\n[parameters]\n"controller.pid.deriv" = "sideways"\n',
            r"'sideways' is not allowed; allowed: on_error",
        ),
        ('scenario = "paper_step"\n[parameters]\n"scenario.timeline[4].qd2" = -20.0\n', r"run 0 .*no entry \[4\]"),
        (
            'scenario = "paper_step"\n[parameters]\n"scenario.plant.h2_init_cm" = 99.0\n',
            r"h2_init_cm: must be a number in \[0, 30\]",
        ),
        ('scenario = "paper_step"\n[parameters]\nvariant = "x"\n', r"there are no \[variants.NAME\] tables"),
    ],
)
def test_bad_study_files_say_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(study.StudyError, match=message) as info:
        study.plan(study.load(p))
    assert str(p) in str(info.value)


def test_bad_study_file_on_the_command_line(tmp_path: Path) -> None:
    p = write(tmp_path, 'scenario = "paper_step"\n[parameters]\n"plant.model.a9" = 1.0\n')
    proc = subprocess.run([str(HIL), "sweep", str(p), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert proc.returncode == 2 and "is not a plant key" in proc.stderr and "Traceback" not in proc.stderr


# ---- runs -----------------------------------------------------------------------------------------------------


def test_decoders_equal_read_log(tmp_path: Path, build_dir: Path) -> None:
    """The bulk decoders of one run's LCM log and of its records give telemetry.read_log's table and truth
    join, column for column (and the log's counts; the records count their two channels)."""
    st = study.load(write(tmp_path, SMALL.format(runs=1)))
    task = study_exec.make_tasks(study.plan(st), build_dir, study_run.binary_hashes(build_dir), False, tmp_path)[0]
    cmd = study_run.sil_command(task, tmp_path) + ["--lcm-log", str(tmp_path / "run.lcmlog")]
    subprocess.run(cmd, check=True, capture_output=True)
    lcmtypes.load_types(build_dir)
    ref = telemetry.read_log(tmp_path / "run.lcmlog", build_dir, join="utime")
    status = (tmp_path / study_run.STATUS_RECORDS).read_bytes()
    truth = (tmp_path / study_run.TRUTH_RECORDS).read_bytes()
    for got in (study_run.decode_log((tmp_path / "run.lcmlog").read_bytes()), study_run.decode_records(status, truth)):
        assert set(got.columns) == set(ref.columns) and got.join == ref.join
        for c in ref.columns:
            assert np.array_equal(got[c], ref[c], equal_nan=True), c
        assert got.truth_max_h1 == ref.truth_max_h1 and np.array_equal(got.truth_t, ref.truth_t)
    assert study_run.decode_log((tmp_path / "run.lcmlog").read_bytes()).counts == ref.counts
    channels = {k: v for k, v in ref.counts.items() if k != lcmtypes.CH_BUS}
    assert study_run.decode_records(status, truth).counts == channels
    with pytest.raises(ValueError, match="truncated"):
        study_run.decode_log((tmp_path / "run.lcmlog").read_bytes()[:-7])
    with pytest.raises(ValueError, match="truncated"):
        study_run.decode_records(status[:-7], truth)


def test_a_worker_with_other_binaries_is_refused(tmp_path: Path, build_dir: Path, small_study: Path) -> None:
    st = study.load(small_study)
    wrong = {"tank-sil": "0" * 64}
    task = study_exec.make_tasks(study.plan(st), build_dir, wrong, False, tmp_path)[0]
    with pytest.raises(study_run.BinaryMismatch, match="has other binaries"):
        study_run.execute(task)


def test_rows_of_other_binaries_are_refused(tmp_path: Path, small_study: Path) -> None:
    out = tmp_path / "o"
    study_exec.sweep(small_study, out=out, progress=False, plots=False, jobs=1, limit=2)
    lines = (out / study_exec.ROWS_NAME).read_text().splitlines()
    item = json.loads(lines[0])
    item["row"]["sha256_tank-sil"] = "f" * 64
    (out / study_exec.ROWS_NAME).write_text(json.dumps(item) + "\n" + "\n".join(lines[1:]) + "\n")
    with pytest.raises(study.StudyError, match="made by another tank-sil .*--fresh"):
        study_exec.sweep(small_study, out=out, progress=False, plots=False, jobs=1)


def test_same_study_same_table(tmp_path: Path, small_study: Path) -> None:
    a = study_exec.sweep(small_study, out=tmp_path / "a", progress=False, plots=False, jobs=2)
    b = study_exec.sweep(small_study, out=tmp_path / "b", progress=False, plots=False, jobs=1)
    ta = (a / study_exec.TABLE_CSV).read_text()
    assert ta == (b / study_exec.TABLE_CSV).read_text()
    import pyarrow.parquet as pq

    assert pq.read_table(a / study_exec.TABLE_PARQUET).equals(pq.read_table(b / study_exec.TABLE_PARQUET))
    rows = list(pq.read_table(a / study_exec.TABLE_PARQUET).to_pylist())
    assert len(rows) == 10 and [r["run"] for r in rows] == list(range(10))
    assert {r["variant"] for r in rows} == {"pid", "simc"} and not any(r["error"] for r in rows)
    # Every metric of metrics.json is there, and the paper's PID overshoots more than the SIMC PID.
    assert {"step1_overshoot_pct", "step1_settling_time_s", "tripped", "max_true_h1_cm", "spilled2_cm3"} <= set(rows[0])
    pid = [r["step1_overshoot_pct"] for r in rows if r["variant"] == "pid"]
    simc = [r["step1_overshoot_pct"] for r in rows if r["variant"] == "simc"]
    assert all(a > b for a, b in zip(pid, simc, strict=True))  # the same plants, in the same order
    summary = json.loads((a / "summary.json").read_text())
    assert summary["groups"]["variant=pid"]["failures"]["runs"] == 5


def test_killed_study_resumes_where_it_stopped(tmp_path: Path) -> None:
    p = write(tmp_path, SMALL.format(runs=12))
    out = tmp_path / "o"
    cmd = [str(HIL), "sweep", str(p), "--out", str(out), "--jobs", "1", "--no-progress", "--no-plots", "--batch", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    rows = out / study_exec.ROWS_NAME
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if rows.exists() and len(rows.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    k = len(study_exec.read_rows(rows))
    assert 3 <= k < 24, k
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"{k} of 24 runs already in" in again.stderr and f"{24 - k} to do" in again.stderr
    fresh = study_exec.sweep(p, out=tmp_path / "fresh", progress=False, plots=False, jobs=2)
    assert (out / study_exec.TABLE_CSV).read_text() == (fresh / study_exec.TABLE_CSV).read_text()
    nothing = subprocess.run(cmd, capture_output=True, text=True)
    assert "24 of 24 runs already in" in nothing.stderr and "0 to do" in nothing.stderr


def test_dask_local_cluster_gives_the_local_pools_table(tmp_path: Path, small_study: Path) -> None:
    """CI's check (issue 12): a small study on a 2-worker Dask LocalCluster equals the local pool's table."""
    pool = study_exec.sweep(small_study, out=tmp_path / "pool", progress=False, plots=False, jobs=2)
    dask = study_exec.sweep(small_study, out=tmp_path / "dask", progress=False, plots=True, dask_local=2)
    assert (dask / study_exec.TABLE_CSV).read_text() == (pool / study_exec.TABLE_CSV).read_text()
    assert (dask / "summary.md").read_text() == (pool / "summary.md").read_text()
    assert (dask / "study_small_envelope.png").stat().st_size > 0


# ---- summary --------------------------------------------------------------------------------------------------


def test_summary_rates_percentiles_and_worst(tmp_path: Path, small_study: Path) -> None:
    st = study.load(small_study)
    rows = [
        {
            "run": i,
            "variant": "pid",
            "step1_overshoot_pct": float(i),
            "step1_settled": i != 3,
            "tripped": i == 4,
            "safe_cause_names": "0x1000000 (MODEL_RESIDUAL)" if i == 4 else "",
            "error": "",
            "spilled": False,
        }
        for i in range(5)
    ]
    s = study_report.summary(st, rows)
    g = s["groups"]["variant=pid"]
    assert g["failures"]["tripped"] == 0.2 and g["failures"]["trip_causes"] == {"0x1000000 (MODEL_RESIDUAL)": 1}
    assert g["failures"]["not_settled"] == {"step1_settled": 0.2}
    assert g["metrics"]["step1_overshoot_pct"]["p50"] == 2.0 and g["metrics"]["step1_overshoot_pct"]["max"] == 4.0
    assert [w["run"] for w in g["worst"]["step1_overshoot_pct"]] == [4, 3, 2, 1, 0]


def test_sweep_help() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hiltools", "sweep", "--help"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO / "scripts")},
    )
    assert proc.returncode == 0 and "--dask-local" in proc.stdout and "--scheduler" in proc.stdout


def test_hil_runs_have_their_own_keys_and_a_patient_lockstep(small_study: Path) -> None:
    st = study.load(small_study)
    sil_runs, hil_runs = study.plan(st).runs, study.plan(st, hil=True).runs
    assert {r.key for r in sil_runs}.isdisjoint({r.key for r in hil_runs})
    assert all(r.scenario.controller_set["time.lockstep_timeout"] == "10.0" for r in hil_runs)
    assert all("time.lockstep_timeout" not in r.scenario.controller_set for r in sil_runs)
