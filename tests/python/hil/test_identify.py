"""hil identify: the model's simulation against closed forms, and known FOPDT/SOPDT parameters recovered from noisy
synthetic bump tests with a dead time that is not a whole number of samples (docs/tuning.md)."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hiltools import identify

H = 0.1  # sample period, s
T_STEP = 10.0  # the bump, on a sample instant
DU = 20.0  # cm^3/s
U0 = 95.0
Y0 = 9.0


def _fopdt_step(t: np.ndarray, t0: float, k: float, tau: float, theta: float) -> np.ndarray:
    x = np.clip(t - t0 - theta, 0.0, None)
    return np.asarray(k * (1.0 - np.exp(-x / tau)))


def _sopdt_step(t: np.ndarray, t0: float, k: float, t1: float, t2: float, theta: float) -> np.ndarray:
    x = np.clip(t - t0 - theta, 0.0, None)
    return np.asarray(k * (1.0 - (t1 * np.exp(-x / t1) - t2 * np.exp(-x / t2)) / (t1 - t2)))


def _with_noise(y: np.ndarray, snr_db: float, seed: int) -> np.ndarray:
    """Gaussian noise at the signal-to-noise ratio snr_db = 20 log10(std(signal) / std(noise))."""
    sigma = float(np.std(y - y[0])) / 10 ** (snr_db / 20)
    return np.asarray(y + np.random.default_rng(seed).normal(0.0, sigma, y.size))


def test_simulation_matches_closed_forms_with_fractional_dead_time() -> None:
    t = np.arange(0.0, 80.0, H)
    du = DU * (t >= T_STEP)
    for theta in (0.0, 0.05, 1.37, 2.0):
        y = identify.simulate("fopdt", 0.19, 16.2, 0.0, theta, du, H)
        np.testing.assert_allclose(y, DU * _fopdt_step(t, T_STEP, 0.19, 16.2, theta), atol=1e-10)
        y = identify.simulate("sopdt", 0.19, 14.8, 3.3, theta, du, H)
        np.testing.assert_allclose(y, DU * _sopdt_step(t, T_STEP, 0.19, 14.8, 3.3, theta), atol=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fopdt_recovered_within_2_percent(seed: int) -> None:
    # SNR 30 dB: noise std 3.2 % of the response's std (about 0.04 cm on a 3.8 cm bump).
    k, tau, theta = 0.19, 16.2, 2.37  # theta = 23.7 samples
    t = np.arange(0.0, 150.0, H)
    u = U0 + DU * (t >= T_STEP)
    y = _with_noise(Y0 + DU * _fopdt_step(t, T_STEP, k, tau, theta), 30.0, seed)
    m = identify.fit(identify.StepData(t, u, y, "synthetic"), "fopdt")
    assert m.gain_cm_per_cm3s == pytest.approx(k, rel=0.02)
    assert m.tau1_s == pytest.approx(tau, rel=0.02)
    assert m.dead_time_s == pytest.approx(theta, rel=0.02)
    assert m.y0_cm == pytest.approx(Y0, abs=0.01)
    assert m.fit is not None and m.fit.r2 > 0.99


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sopdt_recovered_within_2_percent(seed: int) -> None:
    # SNR 40 dB (noise std 1 % of the response's std); a bump up and back down. tau2 and theta trade off
    # against each other, so the SOPDT needs the quieter record: at 30 dB theta comes back 5 % off.
    k, t1, t2, theta = 0.19, 14.8, 3.3, 1.37  # theta = 13.7 samples
    t = np.arange(0.0, 220.0, H)
    u = U0 + DU * ((t >= T_STEP) & (t < 110.0))
    y = Y0 + DU * (_sopdt_step(t, T_STEP, k, t1, t2, theta) - _sopdt_step(t, 110.0, k, t1, t2, theta))
    m = identify.fit(identify.StepData(t, u, _with_noise(y, 40.0, seed), "synthetic"), "sopdt")
    assert m.gain_cm_per_cm3s == pytest.approx(k, rel=0.02)
    assert m.tau1_s == pytest.approx(t1, rel=0.02)
    assert m.tau2_s == pytest.approx(t2, rel=0.02)
    assert m.dead_time_s == pytest.approx(theta, rel=0.02)


def test_wrong_order_fits_worse() -> None:
    t = np.arange(0.0, 150.0, H)
    u = U0 + DU * (t >= T_STEP)
    y = Y0 + DU * _sopdt_step(t, T_STEP, 0.19, 10.0, 5.0, 0.5)
    d = identify.StepData(t, u, y, "synthetic")
    fo, so = identify.fit(d, "fopdt"), identify.fit(d, "sopdt")
    assert fo.fit is not None and so.fit is not None
    assert so.fit.residual_std_cm < 0.01 * fo.fit.residual_std_cm
    # The FOPDT of a SOPDT puts part of tau2 into the dead time.
    assert fo.dead_time_s > 0.5 + 1.0


def test_csv_round_trip_and_outputs(tmp_path: Path) -> None:
    t = np.arange(0.0, 100.0, H)
    u = U0 + DU * (t >= T_STEP)
    y = Y0 + DU * _fopdt_step(t, T_STEP, 0.2, 12.0, 1.23)
    csv = tmp_path / "states.csv"
    csv.write_text(
        "t,h1,h2,q_cmd\n"
        + "".join(f"{float(a)!r},0,{float(c)!r},{float(b)!r}\n" for a, b, c in zip(t, u, y, strict=True))
    )
    d = identify.load(csv)
    m = identify.fit(d, "fopdt")
    assert m.dead_time_s == pytest.approx(1.23, rel=1e-4)
    identify.save(m, tmp_path / "m.json")
    identify.save(m, tmp_path / "m.toml")
    back = identify.model_from_dict(json.loads((tmp_path / "m.json").read_text()))
    assert back.tau1_s == pytest.approx(m.tau1_s)
    assert tomllib.loads((tmp_path / "m.toml").read_text())["fit"]["r2"] == pytest.approx(1.0)
    identify.plot(d, [m], tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_irregular_samples_are_resampled(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.08, 0.12, 1500))
    u = U0 + DU * (t >= 20.0)
    y = Y0 + DU * _fopdt_step(t, 20.0, 0.2, 12.0, 1.5)
    csv = tmp_path / "t.csv"
    csv.write_text(
        "t,q_cmd,h2\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(t, u, y, strict=True))
    )
    d = identify.load(csv)
    assert np.ptp(np.diff(d.t)) < 1e-9
    m = identify.fit(d, "fopdt")
    # The step falls between resampled instants: up to one period of the dead time is uncertain.
    assert m.dead_time_s == pytest.approx(1.5, abs=0.12)
    assert m.tau1_s == pytest.approx(12.0, rel=0.02)


def test_bad_data_is_refused(tmp_path: Path) -> None:
    t = np.arange(0.0, 10.0, H)
    with pytest.raises(identify.IdentifyError, match="never changes"):
        identify.fit(identify.StepData(t, np.full(t.size, U0), np.full(t.size, Y0), "flat"), "fopdt")
    bad = tmp_path / "x.csv"
    bad.write_text("t,a,b\n0,1,2\n")
    with pytest.raises(identify.IdentifyError, match="no column q_cmd, h2"):
        identify.load(bad)
    with pytest.raises(identify.IdentifyError, match="no such file"):
        identify.load(tmp_path / "missing.lcmlog")
    with pytest.raises(identify.IdentifyError, match="kind"):
        identify.fit(identify.StepData(t, t, t, "x"), "third")
    assert math.isnan(identify.Model("fopdt", 1, 1, 0, 0).u0_cm3s)
