"""hil calibrate (hiltools.calibrate*): the simulator against scipy's solve_ivp, the fit on synthetic data of known
truth, the refusals and warnings, and the recovery of the emulator's own perturbed parameters from SIL recordings
(scenarios/calibration_excitation.toml), from the LCM log and from the candump log alike."""

from __future__ import annotations

import json
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hiltools import calibrate as cal
from hiltools import calibrate_data as cdata
from hiltools.calibrate_model import Grid, PumpCurve, readings, simulate

REPO = Path(__file__).resolve().parents[3]
HIL = REPO / "scripts" / "hil"
SCENARIO = REPO / "scenarios" / "calibration_excitation.toml"

# The perturbed rig of the SIL test (+-10..15 % off Table I, a pump 8 % strong, both sensors delayed), and the
# one of the --fit-areas test (areas off too; the pump gain is held at 1 there, which it is).
RIG = {"a1": 16.016, "a2": 12.87, "a3": 23.0, "tc": 0.87, "pump_gain": 1.08, "delay1": 0.10, "delay2": 0.25}
RIG_AREAS = {"a1": 12.87, "a2": 16.016, "a3": 17.6, "tc": 1.13, "area1": 35.2, "area2": 28.16}
KEYS = {
    "a1": "model.a1",
    "a2": "model.a2",
    "a3": "model.a3",
    "tc": "model.tc",
    "area1": "model.area1",
    "area2": "model.area2",
    "pump_gain": "pump.gain",
    "delay1": "level1.delay",
    "delay2": "level2.delay",
}
DURATION_S = "240"


def _close(got: float, want: float, rel: float = 0.02) -> bool:
    return abs(got - want) <= rel * abs(want)


def _recovered(name: str, got: float, want: float) -> bool:
    """Within 2 %; a delay within one control period (10 ms), the resolution of the readings' time stamps, since
    2 % of 0.1 s is a fifth of a period."""
    return abs(got - want) <= 0.01 if name.startswith("delay") else _close(got, want)


def _params(k: int = 1, **over: float) -> dict[str, np.ndarray]:
    base = {"a1": 14.3, "a2": 14.3, "a3": 20.0, "area1": 32.0, "area2": 32.0, "tc": 1.0, "pump_gain": 1.0}
    base.update(over)
    return {n: np.full(k, v) for n, v in base.items()}


def test_simulator_matches_solve_ivp() -> None:
    """Levels at every sample and at delayed times between samples, against DOP853 on the exact ODE (unregularised
    roots, the pump state integrated too), for a staircase whose steps fall between the RK4 nodes."""
    dt, n = 0.01, 3000
    rng = np.random.default_rng(4)
    u = np.repeat(rng.choice([30.0, 70.0, 110.0], size=25), 137)[:n]
    g, tc = 1.05, 0.8

    def f(t: float, x: np.ndarray, q: float) -> list[float]:
        h1, h2, qp = x
        q12 = 20.0 * np.sign(h1 - h2) * np.sqrt(abs(h1 - h2))
        return [(qp - 14.3 * np.sqrt(h1) - q12) / 32.0, (q12 - 14.3 * np.sqrt(h2)) / 32.0, (g * q - qp) / tc]

    x = np.array([8.0, 5.0, 60.0])
    ref = [x]
    edges = np.concatenate([[0], np.nonzero(np.diff(u))[0] + 1, [n]])
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(
            f, (a * dt, b * dt), x, args=(u[a],), t_eval=np.arange(a + 1, b + 1) * dt, rtol=1e-11, atol=1e-12,
            method="DOP853",
        )  # fmt: skip
        ref += list(sol.y.T)
        x = sol.y[:, -1]
    ref_arr = np.array(ref)
    traj = simulate(
        Grid(u, dt, 0.2), _params(tc=tc, pump_gain=g), PumpCurve("gain"), 300.0, np.array([[8.0, 5.0, 60.0]])
    )
    t = np.arange(n) * dt
    y1, y2 = readings(traj, t, np.array([0.0]), np.array([0.0]))
    assert np.max(np.abs(y1[0] - ref_arr[:n, 0])) < 2e-4
    assert np.max(np.abs(y2[0] - ref_arr[:n, 1])) < 2e-4
    d = 0.137  # between samples and between nodes
    y1d, y2d = readings(traj, t, np.array([d]), np.array([d]))
    tr = np.arange(n + 1) * dt
    late = t > d
    assert np.max(np.abs(y1d[0] - np.interp(t - d, tr, ref_arr[:, 0]))[late]) < 2e-4
    assert np.max(np.abs(y2d[0] - np.interp(t - d, tr, ref_arr[:, 1]))[late]) < 2e-4
    assert np.max(np.abs(traj.qp[0, : n + 1] - ref_arr[:, 2])) < 1e-8


def _synthetic(truth: dict[str, float], u: np.ndarray, seed: int, noise: float = 0.02) -> cdata.Record:
    """A record from the model itself at a finer step than the fit's, with noise and the sensors' 0.01 cm steps."""
    dt = 0.01
    p = _params(**{k: v for k, v in truth.items() if not k.startswith("delay") and k != "dead_band"})
    curve = PumpCurve("deadband") if "dead_band" in truth else PumpCurve("gain")
    if "dead_band" in truth:
        p["dead_band"] = np.array([truth["dead_band"]])
    traj = simulate(Grid(u, dt, 0.05), p, curve, 300.0, np.array([[6.0, 4.0, 65.0]]))
    t = np.arange(u.size) * dt
    y1, y2 = readings(traj, t, np.array([truth.get("delay1", 0.0)]), np.array([truth.get("delay2", 0.0)]))
    rng = np.random.default_rng(seed)
    q = 0.01
    y1n = np.round((y1[0] + rng.normal(0, noise, u.size)) / q) * q
    y2n = np.round((y2[0] + rng.normal(0, noise, u.size)) / q) * q
    return cdata.Record("synthetic", Path("synthetic"), dt, u, y1n, y2n, np.full(u.size, np.nan))


def _staircase(seconds: float, seed: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    levels = rng.choice([30.0, 50.0, 70.0, 90.0], size=int(seconds / 8) + 1)
    return np.repeat(levels, 800)[: int(seconds / 0.01)]


def test_fit_recovers_synthetic_truth() -> None:
    truth = {"a1": 15.5, "a2": 13.1, "a3": 22.0, "tc": 1.2, "pump_gain": 0.93, "dead_band": 4.0,
             "delay1": 0.15, "delay2": 0.3}  # fmt: skip
    rec = _synthetic(truth, _staircase(160.0), seed=7)
    f, st, warnings = cal.calibrate([rec], cal.Options(pump_curve="deadband", starts=1, screen=6))
    got = f.values()
    for name in ("a1", "a2", "a3", "tc", "pump_gain"):
        assert _close(got[name], truth[name]), (name, got[name], truth[name])
    for name in ("delay1", "delay2", "dead_band"):
        assert abs(got[name] - truth[name]) < 0.02 * (10.0 if name == "dead_band" else 1.0), (name, got[name])
    # The intervals are honest here (white noise, the model's own structure): truth inside 99 % of them.
    for i, name in enumerate(f.problem.free):
        assert abs(got[name] - truth[name]) < 2.6 * st.std_ar1[i], (name, got[name], st.std_ar1[i])
    rms = st.rms["synthetic"]
    assert 0.02 / np.sqrt(5) * 0.9 < rms["h1"] < 0.02 / np.sqrt(5) * 1.15  # block means of 5 noisy samples
    assert abs(st.corr[0, 0] - 1.0) < 1e-9


def test_constant_command_warns_that_a_steady_state_cannot_separate() -> None:
    u = np.full(3000, 65.0)
    rec = _synthetic({"a1": 14.3}, u, seed=1)
    f, st, warnings = cal.calibrate([rec], cal.Options(pump_curve="gain", starts=1, screen=0))
    text = "\n".join(warnings)
    assert "nearly constant" in text
    assert "poorly determined" in text or "correlated" in text


def test_fit_areas_with_a_fitted_pump_gain_is_refused() -> None:
    rec = _synthetic({"a1": 14.3}, _staircase(30.0), seed=1)
    for curve in ("gain", "deadband", "pwl"):
        with pytest.raises(cal.CalibrationError, match="not separable"):
            cal.setup([rec], cal.Options(fit_areas=True, pump_curve=curve))
    problem = cal.setup([rec], cal.Options(fit_areas=True))  # auto: the gain is held
    assert "pump_gain" not in problem.free and {"area1", "area2"} <= set(problem.free)
    with pytest.raises(cal.CalibrationError, match="parameter 'a4' is not known"):
        cal.setup([rec], cal.Options(fix={"a4": 1.0}))


def test_unusable_logs_are_refused_with_the_reason(tmp_path: Path) -> None:
    with pytest.raises(cdata.DataError, match="no such file"):
        cdata.load(tmp_path / "missing.lcmlog")
    text = tmp_path / "notes.txt"
    text.write_text("this is not a log\n")
    with pytest.raises(cdata.DataError, match="not a candump"):
        cdata.load(text)
    nosync = tmp_path / "nosync.log"
    nosync.write_text("(0.000000) vcan0 110#6081921800000000\n")
    with pytest.raises(cdata.DataError, match="no SYNC frames"):
        cdata.load(nosync)
    r = subprocess.run([str(HIL), "calibrate", str(text)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "not a candump" in r.stderr


def _record_sil(tmp: Path, name: str, plant_set: dict[str, float], seed: int, duration: str = DURATION_S) -> Path:
    """A SIL run of the excitation scenario on a perturbed plant (noise on: the sensors' defaults)."""
    text = SCENARIO.read_text()
    inline = ", ".join(f'"{KEYS[k]}" = {v!r}' for k, v in plant_set.items())
    text = text.replace("seed = 15\n", f"seed = {seed}\nset = {{ {inline} }}\n", 1)
    path = tmp / f"{name}.toml"
    path.write_text(text)
    out = tmp / name
    cmd = [str(HIL), "run", str(path), "--sil", "--out", str(out), "--duration", duration, "--no-progress"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    return out


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _record_sil(tmp_path_factory.mktemp("calibrate"), "rig", RIG, 15)


def test_recovers_the_emulators_perturbed_parameters(rig_run: Path) -> None:
    rec = cdata.load(rig_run / "run.lcmlog").trimmed()
    assert rec.truth == {"a1": RIG["a1"], "a2": RIG["a2"], "a3": RIG["a3"]}  # the plant ran what we asked
    f, st, warnings = cal.calibrate([rec], cal.Options(pump_curve="deadband", starts=1, screen=8))
    got = f.values()
    for name, want in RIG.items():
        assert _recovered(name, got[name], want), (name, got[name], want)
    assert got["dead_band"] < 0.5
    assert all(v["h1"] < 0.012 and v["h2"] < 0.012 for v in st.rms.values())


def test_candump_log_gives_the_lcm_logs_record(rig_run: Path) -> None:
    a = cdata.load(rig_run / "run.lcmlog")
    b = cdata.load(rig_run / "bus.log")
    n = min(a.n, b.n)
    assert n > 0.99 * a.n
    assert np.array_equal(a.u[:n], b.u[:n])
    for x, y in ((a.y1, b.y1), (a.y2, b.y2)):
        both = np.isfinite(x[:n]) & np.isfinite(y[:n])
        assert np.count_nonzero(both) > 0.99 * n
        assert np.max(np.abs(x[:n][both] - y[:n][both])) < 1e-9


def test_cli_writes_a_plant_config_that_tank_sil_loads(rig_run: Path, tmp_path: Path, build_dir: Path) -> None:
    """From the candump log, pump curve auto (piecewise linear: the run holds 7 command levels)."""
    out = tmp_path / "cal"
    cmd = [str(HIL), "calibrate", str(rig_run / "bus.log"), "--out", str(out), "--starts", "1", "--screen", "4"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "calibration.json").read_text())
    assert summary["pump_curve"]["kind"] == "pwl"
    params = summary["parameters"]
    for name in ("a1", "a2", "a3", "tc"):
        assert _close(params[name]["value"], RIG[name]), name
        lo, hi = params[name]["ci95_ar1"]
        assert lo < params[name]["value"] < hi
    for i, knot in enumerate(summary["pump_curve"]["knots"]):
        assert _close(params[f"pump_q{i}"]["value"], RIG["pump_gain"] * knot), knot
    ini = (out / "plant.ini").read_text()
    assert "[model]" in ini and "gain = " in ini and (out / "fit_bus.png").stat().st_size > 10000
    sil = subprocess.run(
        [str(build_dir / "bin" / "tank-sil"), "--plant-config", str(out / "plant.ini"), "--duration", "0.5", "--quiet"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert sil.returncode == 0, sil.stderr
    ranges = tomllib.loads((out / "study_ranges.toml").read_text())["parameters"]
    assert set(ranges) >= {"plant.model.a1", "plant.model.tc", "plant.level2.delay"}
    assert ranges["plant.model.a1"]["dist"] == "normal" and _close(ranges["plant.model.a1"]["mean"], RIG["a1"])
    # A study takes the table as it is (every key and bound checked by the study parser).
    from hiltools import study

    table = (out / "study_ranges.toml").read_text().split("\n[parameters]\n", 1)[1]
    study_file = tmp_path / "rig_study.toml"
    study_file.write_text(
        f'name = "rig"\nscenario = "{REPO / "scenarios" / "paper_step.toml"}"\n[sampling]\nruns = 4\n'
        f"[parameters]\n{table}"
    )
    assert len(study.points(study.load(study_file))) == 4


def test_fit_areas_recovers_areas_and_coefficients(tmp_path: Path) -> None:
    run = _record_sil(tmp_path, "areas", RIG_AREAS, 16, "180")
    rec = cdata.load(run / "run.lcmlog").trimmed()
    f, st, warnings = cal.calibrate([rec], cal.Options(fit_areas=True, starts=1, screen=8))
    got = f.values()
    for name, want in RIG_AREAS.items():
        assert _close(got[name], want), (name, got[name], want)
    assert any("correlated" in w for w in warnings)  # A and a trade against each other: said, not hidden


def test_candump_frames_lost_leave_gaps_not_a_shifted_clock(rig_run: Path, tmp_path: Path) -> None:
    """candump in a loaded sandbox lost 8 % of the frames (SYNC included); the SYNC counter keeps the clock."""
    lines = (rig_run / "bus.log").read_text().splitlines()
    kept = [x for i, x in enumerate(lines) if i % 23 != 5]  # every 23rd frame, whatever it is
    lossy = tmp_path / "lossy.log"
    lossy.write_text("\n".join(kept) + "\n")
    full = cdata.load(rig_run / "bus.log")
    part = cdata.load(lossy)
    n = min(full.n, part.n)
    assert n > 0.99 * full.n
    for x, y in ((full.y1, part.y1), (full.y2, part.y2)):
        both = np.isfinite(x[:n]) & np.isfinite(y[:n])
        assert np.count_nonzero(both) > 0.8 * n  # a period between two lost SYNC frames is left out
        assert np.max(np.abs(x[:n][both] - y[:n][both])) < 1e-9
