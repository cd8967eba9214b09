"""``hil calibrate LOG...``: grey-box calibration of the nonlinear plant model to recorded runs (docs/real-rig.md,
"Calibrating the model to your rig").

Fits the outlet coefficients a1, a2, a3 (and the areas A1, A2 with --fit-areas), the pump's delivered-flow curve
(gain, gain and dead band, or piecewise linear), the pump lag Tc and the two sensors' delays to what the controller
saw: its command and the measured levels (hiltools.calibrate_data), with the emulator's equations
(hiltools.calibrate_model). Output: the fitted values with confidence intervals, correlations and identifiability
warnings, residuals and plots, a tank-plant configuration file and the uncertainty ranges in the form of a study
file's [parameters] table (docs/studies.md).

The fit: scipy.optimize.least_squares (trf, bounded), on parameters scaled to about 1, with a finite-difference
Jacobian whose perturbed parameter sets are simulated together; the starting point is the best of a screened
Latin-hypercube sample of starts (--screen), refined from the best few (--starts). Each record also gets its own
initial state (H1, H2, Qp at its first sample) as nuisance parameters.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares  # type: ignore[import-untyped]
from scipy.stats import qmc  # type: ignore[import-untyped]

from . import lcmtypes
from .calibrate_data import DataError, Record, load
from .calibrate_model import Grid, PumpCurve, readings, simulate

PUMP_CURVES = ("auto", "fixed", "gain", "deadband", "pwl")
NUISANCE = ("h1_0", "h2_0", "qp_0")
Z95 = 1.959964  # two-sided 95 % quantile of the normal distribution


@dataclass(frozen=True)
class Spec:
    """A model parameter: its plant-config key (None: tank-plant has none), unit, default (Table I) and bounds."""

    key: str | None
    unit: str
    default: float
    lo: float
    hi: float
    scale: float  # typical size, for the optimiser's scaling and the screening's spread
    text: str


SPECS: dict[str, Spec] = {
    "a1": Spec("model.a1", "cm^(5/2)/s", 14.3, 0.1, 1000.0, 14.3, "outlet coefficient of tank 1"),
    "a2": Spec("model.a2", "cm^(5/2)/s", 14.3, 0.1, 1000.0, 14.3, "outlet coefficient of tank 2"),
    "a3": Spec("model.a3", "cm^(5/2)/s", 20.0, 0.1, 1000.0, 20.0, "connection tank 1 -> tank 2"),
    "area1": Spec("model.area1", "cm^2", 32.0, 1.0, 10000.0, 32.0, "cross section A1"),
    "area2": Spec("model.area2", "cm^2", 32.0, 1.0, 10000.0, 32.0, "cross section A2"),
    "tc": Spec("model.tc", "s", 1.0, 0.01, 100.0, 1.0, "pump lag Tc"),
    "delay1": Spec("level1.delay", "s", 0.0, 0.0, 2.0, 0.1, "delay of the level-1 reading"),
    "delay2": Spec("level2.delay", "s", 0.0, 0.0, 2.0, 0.1, "delay of the level-2 reading"),
    "pump_gain": Spec("pump.gain", "", 1.0, 0.1, 10.0, 1.0, "delivered flow per unit commanded"),
    "dead_band": Spec(None, "cm^3/s", 0.0, 0.0, 150.0, 5.0, "command below which the pump delivers nothing"),
}


class CalibrationError(ValueError):
    """The options or the data do not allow the fit asked for; the message says what is needed."""


@dataclass
class Options:
    fit_areas: bool = False
    pump_curve: str = "auto"
    pump_gain: float = 1.0  # with pump_curve "fixed" (and under --fit-areas): the gain held
    knots: tuple[float, ...] = ()  # pwl knots (default: the held command levels)
    fix: dict[str, float] = field(default_factory=dict)
    init: dict[str, float] = field(default_factory=dict)
    max_delay_s: float = 2.0
    step_s: float = 0.2
    resample_s: float = 0.05
    starts: int = 2
    screen: int = 32
    seed: int = 1
    qmax: float = 300.0
    bootstrap: int = 0
    block_s: float = 20.0


@dataclass
class Series:
    """A record's measurements as the fit compares them: block means of the readings at their mean times."""

    record: Record
    grid: Grid
    t: np.ndarray  # (B,) block mean times, s
    y1: np.ndarray
    y2: np.ndarray


def _series(rec: Record, opts: Options) -> Series:
    b = max(1, int(round(opts.resample_s / rec.dt_s)))
    nb = rec.n // b
    y1 = rec.y1[: nb * b].reshape(nb, b)
    y2 = rec.y2[: nb * b].reshape(nb, b)
    ok = np.all(np.isfinite(y1), axis=1) & np.all(np.isfinite(y2), axis=1)
    t = (np.arange(nb) * b + 0.5 * (b - 1)) * rec.dt_s
    # A reading at t is the level at t - d; times before the record's start have no model, whatever d is.
    ok &= t >= opts.max_delay_s
    if np.count_nonzero(ok) < 20:
        raise CalibrationError(f"{rec.path}: fewer than 20 usable samples after the first {opts.max_delay_s} s")
    m = max(2, int(round(opts.step_s / rec.dt_s)))
    return Series(rec, Grid(rec.u, rec.dt_s, m * rec.dt_s), t[ok], y1[ok].mean(axis=1), y2[ok].mean(axis=1))


def held_levels(rec: Record, min_hold_s: float = 5.0) -> list[float]:
    """The command levels held for at least min_hold_s (manual-mode plateaus), rounded to 0.1 cm^3/s."""
    u = rec.u
    change = np.nonzero(np.abs(np.diff(u)) > 1e-9)[0] + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [u.size]])
    out = {round(float(u[s]), 1) for s, e in zip(starts, ends, strict=True) if (e - s) * rec.dt_s >= min_hold_s}
    return sorted(x for x in out if x > 0)


@dataclass
class Problem:
    """The parameters of a fit: which are free (with bounds and scales), which fixed, and the records."""

    series: list[Series]
    curve: PumpCurve
    free: list[str]  # global free parameters, in vector order
    fixed: dict[str, float]  # every other model parameter
    lo: np.ndarray
    hi: np.ndarray
    scale: np.ndarray
    x0: np.ndarray  # starting point (physical units)
    qmax: float

    @property
    def n_global(self) -> int:
        return len(self.free)

    @property
    def names(self) -> list[str]:
        out = list(self.free)
        for s in self.series:
            out += [f"{s.record.name}.{n}" for n in NUISANCE]
        return out

    def model_params(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """theta (K, P) -> every model parameter as (K,)."""
        k = theta.shape[0]
        p = {n: np.full(k, v) for n, v in self.fixed.items()}
        for i, n in enumerate(self.free):
            p[n] = theta[:, i]
        return p

    def predict(self, theta: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
        """Model readings of record r for K parameter sets: (K, B) each."""
        s = self.series[r]
        p = self.model_params(theta)
        j = self.n_global + 3 * r
        traj = simulate(s.grid, p, self.curve, self.qmax, theta[:, j : j + 3])
        return readings(traj, s.t, p["delay1"], p["delay2"])

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Measured minus model, every record, both sensors: (K, M), cm."""
        parts = []
        for r, s in enumerate(self.series):
            m1, m2 = self.predict(theta, r)
            parts += [s.y1[None, :] - m1, s.y2[None, :] - m2]
        return np.concatenate(parts, axis=1)


def _pump_curve(records: list[Record], opts: Options) -> PumpCurve:
    kind = opts.pump_curve
    levels = sorted({x for r in records for x in held_levels(r)})
    if kind == "auto":
        kind = "pwl" if len(levels) >= 5 and not opts.fit_areas else ("fixed" if opts.fit_areas else "deadband")
    if kind == "pwl":
        knots = opts.knots or tuple(levels)
        if len(knots) < 2 or any(b <= a for a, b in zip(knots, knots[1:], strict=False)):
            raise CalibrationError(
                f"--pump-curve pwl: needs at least 2 increasing knots (command levels held >= 5 s in the logs: "
                f"{', '.join(f'{x:g}' for x in levels) or 'none'}); give them with --knots Q1,Q2,..."
            )
        if opts.fit_areas:
            raise CalibrationError(
                "--fit-areas with a fitted pump curve: the areas and the pump's gain are not separable from levels "
                "(A dH/dt = g f(u) - ...: scaling A, a and g together changes nothing); use --pump-curve fixed "
                "(with --pump-gain G, e.g. from commissioning's pump-curve measurement) or fix the areas"
            )
        return PumpCurve("pwl", tuple(float(x) for x in knots))
    if kind in ("gain", "deadband") and opts.fit_areas and "pump_gain" not in opts.fix:
        raise CalibrationError(
            "--fit-areas with a fitted pump gain: the areas and the gain are not separable from levels (scaling A, "
            "a1..a3 and the gain together leaves every level unchanged); use --pump-curve fixed --pump-gain G, or "
            "--fix pump_gain=G"
        )
    return PumpCurve("gain" if kind == "fixed" else kind)


def setup(records: list[Record], opts: Options) -> Problem:
    """The fit's parameters for these records and options."""
    for name in list(opts.fix) + list(opts.init):
        if name not in SPECS and not name.startswith("pump_q"):
            raise CalibrationError(f"parameter '{name}' is not known; allowed: {', '.join(SPECS)}, pump_q<i> (pwl)")
    if not records:
        raise CalibrationError("no recordings given")
    if not 0.0 < opts.max_delay_s <= 60.0:
        raise CalibrationError(f"--max-delay {opts.max_delay_s}: must be in (0, 60] s")
    curve = _pump_curve(records, opts)
    series = [_series(r, opts) for r in records]
    free = ["a1", "a2", "a3"] + (["area1", "area2"] if opts.fit_areas else []) + ["tc", "delay1", "delay2"]
    if curve.kind == "pwl":
        free += list(curve.names())
    elif opts.pump_curve != "fixed" and not (opts.pump_curve == "auto" and opts.fit_areas):
        free += list(curve.names())
    free = [n for n in free if n not in opts.fix]
    fixed = {n: s.default for n, s in SPECS.items() if n not in free}
    fixed["pump_gain"] = opts.pump_gain
    fixed.update(opts.fix)
    if curve.kind == "pwl":
        for i, n in enumerate(curve.names()):
            fixed.setdefault(n, opts.pump_gain * curve.knots[i])
    for n in list(fixed):
        if n in free:
            del fixed[n]
    lo, hi, scale, x0 = [], [], [], []
    for n in free:
        if n.startswith("pump_q"):
            q = curve.knots[int(n[6:])]
            spec = Spec(None, "cm^3/s", q * opts.pump_gain, 0.0, opts.qmax, max(q, 1.0), "")
        else:
            spec = SPECS[n]
        hi_n = min(spec.hi, opts.max_delay_s) if n.startswith("delay") else spec.hi
        lo.append(spec.lo)
        hi.append(hi_n)
        scale.append(spec.scale)
        x0.append(
            float(
                np.clip(opts.init.get(n, spec.default if not n.startswith("pump_q") else spec.default), spec.lo, hi_n)
            )
        )
    for s in series:
        # The first measured levels (a few samples' mean) and the pump at rest at the first command.
        y1 = s.record.y1[np.isfinite(s.record.y1)][:20]
        y2 = s.record.y2[np.isfinite(s.record.y2)][:20]
        g = opts.init.get("pump_gain", opts.pump_gain)
        for v, (lo_v, hi_v, sc) in zip(
            (float(np.mean(y1)), float(np.mean(y2)), float(np.clip(g * s.record.u[0], 0.0, opts.qmax))),
            ((0.0, 50.0, 5.0), (0.0, 50.0, 5.0), (0.0, opts.qmax, 50.0)),
            strict=True,
        ):
            lo.append(lo_v)
            hi.append(hi_v)
            scale.append(sc)
            x0.append(float(np.clip(v, lo_v, hi_v)))
    return Problem(series, curve, free, fixed, np.array(lo), np.array(hi), np.array(scale), np.array(x0), opts.qmax)


@dataclass
class Fit:
    """The optimum and what follows from it."""

    problem: Problem
    theta: np.ndarray  # (P,) physical units
    residuals: np.ndarray  # (M,)
    jac: np.ndarray  # (M, P) in physical units
    cost: float  # sum of squares / 2
    nfev: int
    starts: list[dict[str, Any]]  # each refined start: its cost and values
    status: str

    def values(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.problem.names, self.theta, strict=True)}


def _batch(problem: Problem, theta: np.ndarray, jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """Residuals at theta and, with jacobian, their forward-difference Jacobian (physical units): per record the
    base set and every perturbed set are simulated together, which costs little more than the base alone."""
    p = theta.size
    step = 1e-6 * np.maximum(np.abs(theta), problem.scale)
    step = np.where(theta + step > problem.hi, -step, step)  # stay inside the bounds
    g = problem.n_global
    parts: list[np.ndarray] = []
    jparts: list[np.ndarray] = []
    for r, s in enumerate(problem.series):
        cols = list(range(g)) + [g + 3 * r + i for i in range(3)] if jacobian else []
        batch = np.tile(theta, (1 + len(cols), 1))
        for row, c in enumerate(cols):
            batch[1 + row, c] += step[c]
        m1, m2 = problem.predict(batch, r)
        parts += [s.y1 - m1[0], s.y2 - m2[0]]
        if jacobian:
            b = s.t.size
            jr = np.zeros((2 * b, p))
            for row, c in enumerate(cols):
                jr[:b, c] = -(m1[1 + row] - m1[0]) / step[c]
                jr[b:, c] = -(m2[1 + row] - m2[0]) / step[c]
            jparts.append(jr)
    return np.concatenate(parts), (np.concatenate(jparts) if jacobian else None)


def _refine(problem: Problem, start: np.ndarray, max_nfev: int = 40) -> Any:
    # least_squares asks for the Jacobian at the points whose residuals it has just had; computing both in one
    # batch makes the Jacobian nearly free (a rejected step wastes one batch instead of one simulation).
    cache: dict[bytes, tuple[np.ndarray, np.ndarray | None]] = {}

    def at(z: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        th = np.asarray(z * problem.scale, dtype=float)
        key = th.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = _batch(problem, th, True)
        return cache[key]

    def fun(z: np.ndarray) -> np.ndarray:
        return at(z)[0]

    def jac(z: np.ndarray) -> np.ndarray:
        j = at(z)[1]
        assert j is not None
        out: np.ndarray = j * problem.scale[None, :]
        return out

    return least_squares(
        fun,
        start / problem.scale,
        jac=jac,
        bounds=(problem.lo / problem.scale, problem.hi / problem.scale),
        method="trf",
        x_scale="jac",
        max_nfev=max_nfev,
        xtol=1e-9,
        ftol=1e-10,
        gtol=1e-10,
    )


def screened_starts(problem: Problem, n: int, keep: int, seed: int) -> list[np.ndarray]:
    """The starting point and a Latin-hypercube sample around it (globals x0.6 .. x1.6, delays 0 .. the bound),
    ranked by their cost in one batch; the best `keep`, the given start always among them."""
    starts = [problem.x0]
    if n > 0:
        g = problem.n_global
        sample = qmc.LatinHypercube(d=g, seed=seed).random(n)
        batch = np.tile(problem.x0, (n, 1))
        for i, name in enumerate(problem.free):
            if name.startswith("delay"):
                batch[:, i] = problem.lo[i] + sample[:, i] * 0.5 * (problem.hi[i] - problem.lo[i])
            else:
                batch[:, i] = np.clip(problem.x0[i] * 0.6 * (1.6 / 0.6) ** sample[:, i], problem.lo[i], problem.hi[i])
        cost = 0.5 * np.sum(problem.residuals(batch) ** 2, axis=1)
        cost = np.where(np.isfinite(cost), cost, np.inf)
        starts += [batch[i] for i in np.argsort(cost)[: max(0, keep - 1)]]
    return starts


def fit(problem: Problem, opts: Options) -> Fit:
    """Multi-start bounded least squares; the best optimum with its Jacobian."""
    results = []
    for start in screened_starts(problem, opts.screen, max(1, opts.starts), opts.seed):
        res = _refine(problem, start)
        results.append(res)
    best = min(results, key=lambda r: float(r.cost))
    theta = best.x * problem.scale
    resid, jac = _batch(problem, theta, True)
    assert jac is not None
    g = problem.n_global
    starts = [
        {
            "cost": float(r.cost),
            "status": int(r.status),
            "nfev": int(r.nfev),
            "values": {n: float(v) for n, v in zip(problem.free, r.x[:g] * problem.scale[:g], strict=True)},
        }
        for r in results
    ]
    return Fit(problem, theta, resid, jac, float(best.cost), int(sum(r.nfev for r in results)), starts, best.message)


@dataclass
class Stats:
    """Uncertainty at the optimum: covariance s^2 (J^T J)^-1 (white residuals assumed) and a corrected one."""

    std: np.ndarray  # (P,) white-residual standard deviations
    std_ar1: np.ndarray  # (P,) inflated by the residuals' lag-1 correlation (AR(1) effective sample size)
    corr: np.ndarray  # (P, P)
    sigma: float  # residual standard deviation, cm
    rms: dict[str, dict[str, float]]  # record -> sensor -> RMS, cm
    rho1: float  # lag-1 autocorrelation of the residuals (mean over records and sensors)
    inflation: float
    condition: float
    boot: np.ndarray | None = None  # (N, P) bootstrap estimates


def statistics(f: Fit) -> Stats:
    pr = f.problem
    m, p = f.jac.shape
    dof = max(1, m - p)
    s2 = float(f.residuals @ f.residuals) / dof
    jtj = f.jac.T @ f.jac
    d = np.sqrt(np.maximum(np.diag(jtj), 1e-300))
    jn = jtj / np.outer(d, d)
    cov_n = np.linalg.pinv(jn, rcond=1e-13)
    cov = s2 * cov_n / np.outer(d, d)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    ev = np.linalg.eigvalsh(jn)
    cond = float(ev[-1] / max(ev[0], 1e-300))
    rms: dict[str, dict[str, float]] = {}
    rhos = []
    i = 0
    for s in pr.series:
        b = s.t.size
        e1, e2 = f.residuals[i : i + b], f.residuals[i + b : i + 2 * b]
        i += 2 * b
        rms[s.record.name] = {"h1": float(np.sqrt(np.mean(e1**2))), "h2": float(np.sqrt(np.mean(e2**2)))}
        for e in (e1, e2):
            e = e - e.mean()
            rhos.append(float(np.dot(e[1:], e[:-1]) / max(float(np.dot(e, e)), 1e-300)))
    rho = float(np.clip(np.mean(rhos), -0.99, 0.99))
    infl = math.sqrt((1 + max(rho, 0.0)) / (1 - max(rho, 0.0)))
    return Stats(std, std * infl, corr, math.sqrt(s2), rms, rho, infl, cond)


def bootstrap(f: Fit, opts: Options) -> np.ndarray:
    """Moving-block bootstrap of the residuals (blocks of block_s, the same blocks for both sensors, which keeps
    their correlation in time and between them): refits from the optimum, one row per replicate."""
    pr = f.problem
    rng = np.random.default_rng(opts.seed)
    fitted = [pr.predict(f.theta[None, :], r) for r in range(len(pr.series))]
    out = []
    i0 = 0
    offsets = []
    for s in pr.series:
        offsets.append(i0)
        i0 += 2 * s.t.size
    for _ in range(opts.bootstrap):
        new_series = []
        for r, s in enumerate(pr.series):
            b = s.t.size
            e1 = f.residuals[offsets[r] : offsets[r] + b]
            e2 = f.residuals[offsets[r] + b : offsets[r] + 2 * b]
            dt_block = float(np.median(np.diff(s.t))) if b > 1 else 1.0
            L = max(1, min(b, int(round(opts.block_s / dt_block))))
            idx = np.concatenate([np.arange(st, st + L) for st in rng.integers(0, b - L + 1, size=-(-b // L))])[:b]
            new_series.append(Series(s.record, s.grid, s.t, fitted[r][0][0] + e1[idx], fitted[r][1][0] + e2[idx]))
        boot = Problem(new_series, pr.curve, pr.free, pr.fixed, pr.lo, pr.hi, pr.scale, f.theta, pr.qmax)
        res = _refine(boot, f.theta, max_nfev=20)
        out.append(res.x * pr.scale)
    return np.array(out)


def identifiability(f: Fit, st: Stats) -> list[str]:
    """Warnings: what the data cannot tell apart, and why."""
    pr = f.problem
    out: list[str] = []
    g = pr.n_global
    for i in range(g):
        for j in range(i + 1, g):
            c = st.corr[i, j]
            if np.isfinite(c) and abs(c) > 0.95:
                out.append(
                    f"{pr.free[i]} and {pr.free[j]} are correlated {c:+.3f}: the data determine a combination of "
                    f"them better than each"
                )
    for i, n in enumerate(pr.free):
        v = f.theta[i]
        rel = st.std_ar1[i] / abs(v) if abs(v) > 1e-9 else float("inf")
        if n.startswith("delay") or n == "dead_band":
            if st.std_ar1[i] > 0.5 * pr.scale[i]:  # 0.05 s of delay, 2.5 cm^3/s of dead band
                out.append(f"{n} is poorly determined (+-{Z95 * st.std_ar1[i]:.3g} {SPECS[n].unit})")
        elif rel > 0.05:
            out.append(f"{n} is poorly determined (+-{100 * Z95 * rel:.1f} % at 95 %, AR(1)-corrected)")
        span = pr.hi[i] - pr.lo[i]
        if (v - pr.lo[i] < 1e-6 * span and not n.startswith("delay") and n != "dead_band") or pr.hi[
            i
        ] - v < 1e-6 * span:
            out.append(f"{n} = {v:.4g} is at its bound [{pr.lo[i]:g}, {pr.hi[i]:g}]: the optimum may lie beyond it")
    for s in pr.series:
        rec = s.record
        u = rec.u[rec.u > 0]
        name = rec.name
        if u.size == 0 or float(np.std(u)) < 0.05 * float(np.mean(u)):
            out.append(
                f"{name}: the command is nearly constant: one steady state fixes only a1 sqrt(H1) + a2 sqrt(H2) = "
                f"pump flow and H1/H2 = 1 + (a2/a3)^2, not a1, a2, a3 and the pump curve each, nor A against Tc"
            )
        dh = s.y1 - s.y2
        if float(np.ptp(dh)) < 0.5:
            out.append(f"{name}: H1 - H2 spans {float(np.ptp(dh)):.2f} cm only: a3 is seen at one head")
        if float(np.max(s.y2)) < 1.0:
            out.append(f"{name}: tank 2 stays below 1 cm: a2 and a3 are hardly seen")
    if st.condition > 1e10:
        out.append(
            f"the normalised J^T J has condition number {st.condition:.2g}: some combination is not identifiable"
        )
    if len(f.starts) > 1:
        best = min(f.starts, key=lambda e: float(e["cost"]))
        for other in f.starts:
            if other is best or other["cost"] > 1.001 * best["cost"] + 1e-12:
                continue
            diff = max(abs(other["values"][n] - best["values"][n]) / max(abs(best["values"][n]), 1e-9) for n in pr.free)
            if diff > 0.01:
                out.append(f"two starts reached equal costs with values {100 * diff:.1f} % apart: a flat valley")
                break
    if st.rho1 > 0.5:
        out.append(
            f"the residuals are correlated in time (lag-1 {st.rho1:.2f}): the white-noise intervals are too narrow; "
            f"the AR(1)-corrected ones are {st.inflation:.1f}x wider (use --bootstrap for another estimate)"
        )
    return out


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def plant_ini(f: Fit, source: str, plant_keys: set[str] | None) -> str:
    """A tank-plant configuration with the fitted (and held) values (tank-plant --config, tank-sil --plant-config).

    Keys tank-plant does not know (plant_keys from --help-config=json; None: not checked) go in as comments."""
    pr = f.problem
    vals = dict(pr.fixed)
    vals.update({n: float(f.theta[i]) for i, n in enumerate(pr.free)})
    lines = [
        f"# tank-plant configuration calibrated by hil calibrate from {source}",
        f"# {_dt.datetime.now().isoformat(timespec='seconds')}; fitted: {', '.join(pr.free)}",
    ]
    if pr.curve.kind == "pwl":
        q = [vals[n] for n in pr.curve.names()]
        x = np.array(pr.curve.knots)
        gain = float(np.dot(x, q) / np.dot(x, x))
        vals["pump_gain"] = gain
        curve_text = ", ".join(f"{k:g}:{v:.4g}" for k, v in zip(pr.curve.knots, q, strict=True))
        lines.append(f"# pump curve (command:delivered, cm^3/s): {curve_text}; pump.gain is its best slope through 0")
    sections: dict[str, list[str]] = {}
    for n, spec in SPECS.items():
        if spec.key is None:
            continue
        sec, key = spec.key.split(".")
        line = f"{key} = {_fmt(vals[n])}"
        if plant_keys is not None and spec.key not in plant_keys:
            line = f"# {line}   (this tank-plant has no key {spec.key})"
        sections.setdefault(sec, []).append(line)
    if pr.curve.kind == "deadband":
        lines.append(f"# dead band {vals['dead_band']:.4g} cm^3/s: delivered = gain * (command - dead band) above it")
        if plant_keys is not None and "pump.dead_band" in plant_keys:
            sections["pump"].append(f"dead_band = {_fmt(vals['dead_band'])}")
    for sec, items in sections.items():
        lines += ["", f"[{sec}]"] + items
    return "\n".join(lines) + "\n"


def study_ranges(f: Fit, st: Stats) -> str:
    """The [parameters] table of a study file (docs/studies.md): each fitted parameter normal around the fit with
    the AR(1)-corrected standard deviation (bootstrap's when there is one), truncated to the key's range."""
    pr = f.problem
    lines = [
        "# Uncertainty of the calibrated plant (hil calibrate): paste into a study file's [parameters] table",
        "# (docs/studies.md) to sweep the user's rig instead of Table I +- 20 %.",
        "[parameters]",
    ]
    std = st.std_ar1
    if st.boot is not None and st.boot.shape[0] > 1:
        std = np.maximum(std, np.std(st.boot, axis=0, ddof=1))
    for i, n in enumerate(pr.free):
        spec = SPECS.get(n)
        if spec is None or spec.key is None:
            continue
        lo = spec.lo if not n.startswith("delay") else 0.0
        lines.append(
            f'"plant.{spec.key}" = {{ dist = "normal", mean = {_fmt(f.theta[i])}, std = {_fmt(std[i])}, '
            f"low = {_fmt(lo)}, high = {_fmt(spec.hi)} }}"
        )
    return "\n".join(lines) + "\n"


def summary(f: Fit, st: Stats, warnings: list[str]) -> dict[str, Any]:
    pr = f.problem
    params = {}
    for i, n in enumerate(pr.names):
        entry = {
            "value": float(f.theta[i]),
            "std": float(st.std[i]),
            "ci95": [float(f.theta[i] - Z95 * st.std[i]), float(f.theta[i] + Z95 * st.std[i])],
            "ci95_ar1": [float(f.theta[i] - Z95 * st.std_ar1[i]), float(f.theta[i] + Z95 * st.std_ar1[i])],
        }
        if st.boot is not None and st.boot.shape[0] > 1:
            entry["ci95_bootstrap"] = [float(x) for x in np.percentile(st.boot[:, i], [2.5, 97.5])]
        params[n] = entry
    g = pr.n_global
    return {
        "parameters": params,
        "fixed": {n: float(v) for n, v in pr.fixed.items()},
        "pump_curve": {"kind": pr.curve.kind, "knots": list(pr.curve.knots)},
        "correlation": {"names": pr.free, "matrix": [[float(x) for x in row] for row in st.corr[:g, :g]]},
        "rms_cm": st.rms,
        "sigma_cm": st.sigma,
        "residual_lag1": st.rho1,
        "ci_inflation_ar1": st.inflation,
        "condition": st.condition,
        "cost": f.cost,
        "evaluations": f.nfev,
        "starts": f.starts,
        "warnings": warnings,
        "records": [
            {
                "name": s.record.name,
                "path": str(s.record.path),
                "samples": s.record.n,
                "dt_s": s.record.dt_s,
                "compared": int(s.t.size),
                "truth": s.record.truth,
            }
            for s in pr.series
        ],  # fmt: skip
        "assumptions": "white, normal residuals of equal variance on both sensors; the model structure exact; "
        "the intervals from J at the optimum are linearised (ci95) and inflated for the residuals' lag-1 correlation "
        "(ci95_ar1)",
    }


def report_md(f: Fit, st: Stats, warnings: list[str], truth: dict[str, float] | None = None) -> str:
    pr = f.problem
    head = "| parameter | value | 95 % CI (white) | 95 % CI (AR(1)) | unit |"
    lines = [
        "# Calibration",
        "",
        head + (" true |" if truth else ""),
        "|---|---|---|---|---|" + ("---|" if truth else ""),
    ]
    for i, n in enumerate(pr.free):
        unit = SPECS[n].unit if n in SPECS else "cm^3/s"
        label = f"{n} (command {pr.curve.knots[int(n[6:])]:g})" if n.startswith("pump_q") else n
        v, s, s2 = f.theta[i], st.std[i], st.std_ar1[i]
        white = f"{v - Z95 * s:.5g} .. {v + Z95 * s:.5g}"
        ar1 = f"{v - Z95 * s2:.5g} .. {v + Z95 * s2:.5g}"
        row = f"| {label} | {v:.5g} | {white} | {ar1} | {unit} |"
        if truth:
            t = truth.get(n)
            row += f" {t:.5g} ({100 * (v - t) / t:+.2f} %) |" if t else " |"
        lines.append(row)
    lines += ["", f"Held: {', '.join(f'{n} = {v:g}' for n, v in pr.fixed.items())}", ""]
    lines.append("RMS residual (cm): " + "; ".join(
        f"{r}: H1 {v['h1']:.4f}, H2 {v['h2']:.4f}" for r, v in st.rms.items()))  # fmt: skip
    lines.append(f"Residual lag-1 correlation {st.rho1:.2f} (interval inflation {st.inflation:.2f}).")
    lines += ["", "Warnings:" if warnings else "No identifiability warnings."] + [f"- {w}" for w in warnings]
    return "\n".join(lines) + "\n"


def plot(f: Fit, out: Path) -> list[Path]:
    """Per record: measured and fitted levels, the command, the residuals (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    pr = f.problem
    for r, s in enumerate(pr.series):
        m1, m2 = pr.predict(f.theta[None, :], r)
        fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.5, 2]})
        for a, y, m, lab in ((ax[0], s.y1, m1[0], "H1"), (ax[1], s.y2, m2[0], "H2")):
            a.plot(s.t, y, ".", ms=1, color="0.6", label=f"{lab} measured")
            a.plot(s.t, m, "-", lw=1, color="C0", label=f"{lab} fitted model")
            a.set_ylabel("cm")
            a.legend(loc="upper right")
        tt = np.arange(s.record.n) * s.record.dt_s
        ax[2].step(tt, s.record.u, where="post", lw=0.8, color="C2")
        ax[2].set_ylabel("command\ncm^3/s")
        ax[3].plot(s.t, s.y1 - m1[0], lw=0.5, label="H1 residual")
        ax[3].plot(s.t, s.y2 - m2[0], lw=0.5, label="H2 residual")
        ax[3].set_ylabel("cm")
        ax[3].set_xlabel("t (s from the record's first sample)")
        ax[3].legend(loc="upper right")
        fig.suptitle(f"hil calibrate: {s.record.name}")
        fig.tight_layout()
        path = out / f"fit_{s.record.name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_truth(f: Fit, st: Stats, truth: dict[str, float], path: Path) -> None:
    """Relative error of each fitted parameter with a known value, with its 95 % interval (AR(1)-corrected)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pr = f.problem
    rows = [(i, n) for i, n in enumerate(pr.free) if n in truth and abs(truth[n]) > 0]
    fig, ax = plt.subplots(figsize=(8, 0.45 * len(rows) + 1.5))
    for y, (i, n) in enumerate(rows):
        err = 100 * (f.theta[i] - truth[n]) / truth[n]
        half = 100 * Z95 * st.std_ar1[i] / abs(truth[n])
        ax.errorbar(err, y, xerr=half, fmt="o", color="C0", capsize=3)
    ax.axvline(0, color="0.3", lw=0.8)
    for x in (-2, 2):
        ax.axvline(x, color="C3", lw=0.8, ls="--")
    ax.set_yticks(range(len(rows)), [n for _, n in rows])
    ax.set_xlabel("recovered - true, % of true (bars: 95 % interval); dashed: the 2 % test bound")
    ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _kv(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        x = float(value)
    except ValueError:
        x = float("nan")
    if not sep or not name or not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"'{text}': must be NAME=NUMBER, e.g. a1=14.3")
    return name.strip(), x


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0 (got {text})")
    return x


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if not 0 <= n <= 10000:
        raise argparse.ArgumentTypeError(f"must be 0 to 10000 (got {text})")
    return n


def _knots(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': must be increasing numbers separated by commas") from None


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit the nonlinear plant model (a1..a3, pump curve, Tc, sensor delays) to recorded runs",
        description="Grey-box calibration (docs/real-rig.md): fits the emulator's nonlinear model to what the "
        "controller saw in recorded runs (its command and the measured levels; .lcmlog of hil run or the rig, or "
        "candump logs decoded with the DBC) and writes the values with confidence intervals, correlations, "
        "identifiability warnings, plots, a tank-plant configuration (plant.ini) and study ranges.",
    )
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help=".lcmlog or candump -l/-L log; several: one fit")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/calibrate-<timestamp>/)")
    p.add_argument("--fit-areas", action="store_true", help="fit A1 and A2 too (the pump gain is then held)")
    p.add_argument(
        "--pump-curve",
        choices=PUMP_CURVES,
        default="auto",
        help="delivered-flow curve: fixed (gain --pump-gain), gain, deadband (gain and dead band), pwl (piecewise "
        "linear through the held command levels); auto: pwl when the logs hold >= 5 command levels held >= 5 s, "
        "else deadband (fixed with --fit-areas)",
    )
    p.add_argument("--pump-gain", type=_positive, default=1.0, help="gain held by --pump-curve fixed (default: 1)")
    p.add_argument("--knots", type=_knots, default=(), help="pwl knots, cm^3/s, e.g. 30,60,90 (default: held levels)")
    p.add_argument(
        "--fix", type=_kv, action="append", default=[], metavar="NAME=VALUE",
        help=f"hold a parameter ({', '.join(SPECS)}), e.g. delay1=0 (repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--init", type=_kv, action="append", default=[], metavar="NAME=VALUE",
        help="starting value of a fitted parameter (default: Table I, delays 0) (repeatable)",
    )  # fmt: skip
    p.add_argument("--max-delay", type=_positive, default=2.0, help="upper bound of the sensor delays, s (default 2)")
    p.add_argument("--step", type=_positive, default=0.2, help="integration step, s (default 0.2)")
    p.add_argument(
        "--resample", type=_positive, default=0.05, help="readings compared as block means over this, s (default 0.05)"
    )
    p.add_argument("--from", dest="t_from", type=float, default=None, help="use each log from this time, s")
    p.add_argument("--to", dest="t_to", type=float, default=None, help="use each log up to this time, s")
    p.add_argument("--starts", type=_count, default=2, help="starts refined by least squares (default 2)")
    p.add_argument("--screen", type=_count, default=32, help="random starts screened by their cost (default 32)")
    p.add_argument("--seed", type=int, default=1, help="seed of the screening and the bootstrap (default 1)")
    p.add_argument("--qmax", type=_positive, default=300.0, help="pump flow limit, cm^3/s (default 300)")
    p.add_argument("--bootstrap", type=_count, default=0, help="block-bootstrap replicates (default 0: none)")
    p.add_argument("--block", type=_positive, default=20.0, help="bootstrap block length, s (default 20)")
    p.add_argument("--period", type=_positive, default=0.01, help="control period of candump logs, s (default 0.01)")
    p.add_argument(
        "--time", choices=("sync", "stamp"), default="sync", dest="time_base",
        help="candump logs: sample times from the SYNC count (default; lockstep and real time) or the time stamps",
    )  # fmt: skip
    p.add_argument(
        "--truth", type=_kv, action="append", default=[], metavar="NAME=VALUE",
        help="known value of a parameter (an emulator run): a column in the report and recovered_vs_true.png "
        "(repeatable; a1..a3 come from the log's plant truth when it has one)",
    )  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")


def options(args: argparse.Namespace) -> Options:
    return Options(
        fit_areas=args.fit_areas,
        pump_curve=args.pump_curve,
        pump_gain=args.pump_gain,
        knots=args.knots,
        fix=dict(args.fix),
        init=dict(args.init),
        max_delay_s=args.max_delay,
        step_s=args.step,
        resample_s=args.resample,
        starts=max(1, args.starts),
        screen=args.screen,
        seed=args.seed,
        qmax=args.qmax,
        bootstrap=args.bootstrap,
        block_s=args.block,
    )


def _plant_keys() -> set[str] | None:
    from . import config_doc

    try:
        return set(config_doc.keys("plant"))
    except config_doc.ConfigDocError:
        return None


def calibrate(records: list[Record], opts: Options) -> tuple[Fit, Stats, list[str]]:
    problem = setup(records, opts)
    f = fit(problem, opts)
    st = statistics(f)
    if opts.bootstrap:
        st.boot = bootstrap(f, opts)
    return f, st, identifiability(f, st)


def main(args: argparse.Namespace) -> int:
    opts = options(args)
    try:
        records = [load(p, args.period, args.time_base).trimmed().crop(args.t_from, args.t_to) for p in args.logs]
        names = [r.name for r in records]
        for i, r in enumerate(records):
            if names.count(r.name) > 1:
                r.name = f"{r.name}{i}"
        f, st, warnings = calibrate(records, opts)
    except (DataError, CalibrationError) as exc:
        print(f"hil calibrate: {exc}", file=sys.stderr)
        return 2
    out = args.out or lcmtypes.REPO / "results" / f"calibrate-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    truth = {k: v for r in records for k, v in r.truth.items()}
    truth.update(dict(args.truth))
    source = ", ".join(str(p) for p in args.logs)
    (out / "plant.ini").write_text(plant_ini(f, source, _plant_keys()))
    (out / "study_ranges.toml").write_text(study_ranges(f, st))
    (out / "calibration.json").write_text(json.dumps(summary(f, st, warnings), indent=2) + "\n")
    md = report_md(f, st, warnings, truth or None)
    (out / "calibration.md").write_text(md)
    if not args.no_plots:
        plot(f, out)
        if truth:
            plot_truth(f, st, truth, out / "recovered_vs_true.png")
    print(md, end="")
    print(f"hil calibrate: results in {out}")
    return 0
