"""Process identification from a bump test: FOPDT and SOPDT models of H2 by least squares (docs/tuning.md).

Models, u and y as deviations from the first sample (the record must start at rest):

    FOPDT  G(s) = K e^(-theta s) / (tau1 s + 1)
    SOPDT  G(s) = K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1)),  tau1 >= tau2

The model is simulated on the record's own input, held between samples (what a controller's command is), with a
dead time that need not be a whole number of samples: over each sample period the delayed input changes once, at
the fraction the dead time leaves, and both pieces are integrated exactly (matrix exponential). The resulting
discrete model is a linear filter, so one simulation costs one ``scipy.signal.lfilter`` call. The fit adjusts K,
the time constants, the dead time and the level offset y0 (``scipy.optimize.least_squares``, several starts).

Data sources: a ``tank-plant simulate`` STATES.csv, a telemetry.csv of ``hil run``/``analyze``, any CSV with a
time column and two named columns, or an ``.lcmlog`` (controller status q_cmd / h2, or plant truth).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize  # type: ignore[import-untyped]
import scipy.signal  # type: ignore[import-untyped]

KINDS = ("fopdt", "sopdt")
SOURCES = ("status", "truth")


class IdentifyError(ValueError):
    """Data that cannot be identified from (too short, no input change, unknown columns); says what and why."""


@dataclass(frozen=True)
class StepData:
    """A uniformly sampled record: t (s), u (cm^3/s, held from t[k] to t[k+1]), y (cm, measured at t[k])."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    source: str = ""

    @property
    def period_s(self) -> float:
        return float(np.median(np.diff(self.t)))

    def window(self, t0: float | None, t1: float | None) -> StepData:
        """The samples with t0 <= t <= t1 (either bound may be None)."""
        keep = np.ones(self.t.size, dtype=bool)
        if t0 is not None:
            keep &= self.t >= t0
        if t1 is not None:
            keep &= self.t <= t1
        return StepData(self.t[keep], self.u[keep], self.y[keep], self.source)


@dataclass(frozen=True)
class FitQuality:
    r2: float  # 1 - SS_res / SS_tot of y
    nrmse: float  # rms(residual) / (max y - min y)
    fit_percent: float  # 100 (1 - |res| / |y - mean y|), the "fit" of system identification tools
    residual_std_cm: float
    n_samples: int
    sample_period_s: float


@dataclass(frozen=True)
class Model:
    """An identified (or reduced) model; tau2_s = 0 for FOPDT. u0/y0: the operating point it was fitted at."""

    kind: str  # "fopdt" or "sopdt"
    gain_cm_per_cm3s: float
    tau1_s: float
    tau2_s: float
    dead_time_s: float
    u0_cm3s: float = float("nan")
    y0_cm: float = float("nan")
    fit: FitQuality | None = None
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("extra")
        d.update(self.extra)
        if self.fit is None:
            d.pop("fit")
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}

    def frequency_response(self, w: np.ndarray) -> np.ndarray:
        """G(jw), cm per cm^3/s."""
        s = 1j * np.asarray(w, dtype=float)
        den = (self.tau1_s * s + 1.0) * (self.tau2_s * s + 1.0)
        return np.asarray(self.gain_cm_per_cm3s * np.exp(-self.dead_time_s * s) / den)


def model_from_dict(d: dict[str, Any]) -> Model:
    """Inverse of Model.to_dict (unknown keys are kept in extra)."""
    try:
        kind = str(d["kind"])
        if kind not in KINDS:
            raise IdentifyError(f"kind = {kind!r}: allowed: {', '.join(KINDS)}")
        fit = d.get("fit")
        known = {"kind", "gain_cm_per_cm3s", "tau1_s", "tau2_s", "dead_time_s", "u0_cm3s", "y0_cm", "fit", "note"}
        return Model(
            kind=kind,
            gain_cm_per_cm3s=float(d["gain_cm_per_cm3s"]),
            tau1_s=float(d["tau1_s"]),
            tau2_s=float(d.get("tau2_s", 0.0) or 0.0),
            dead_time_s=float(d["dead_time_s"]),
            u0_cm3s=float(d["u0_cm3s"]) if d.get("u0_cm3s") is not None else float("nan"),
            y0_cm=float(d["y0_cm"]) if d.get("y0_cm") is not None else float("nan"),
            fit=FitQuality(**fit) if isinstance(fit, dict) else None,
            note=str(d.get("note", "")),
            extra={k: v for k, v in d.items() if k not in known},
        )
    except KeyError as exc:
        raise IdentifyError(f"model has no '{exc.args[0]}'") from None


# ---- data sources ------------------------------------------------------------------------------------------


def _resample(t: np.ndarray, u: np.ndarray, y: np.ndarray, period: float | None, source: str) -> StepData:
    """Uniform samples: u held (previous value), y interpolated linearly. NaN rows are dropped first."""
    ok = np.isfinite(t) & np.isfinite(u) & np.isfinite(y)
    t, u, y = t[ok], u[ok], y[ok]
    order = np.argsort(t, kind="stable")
    t, u, y = t[order], u[order], y[order]
    if t.size < 10:
        raise IdentifyError(f"{source}: {t.size} usable samples; at least 10 are needed")
    h = float(np.median(np.diff(t))) if period is None else period
    if not h > 0:
        raise IdentifyError(f"{source}: the samples have no time step (all at t = {t[0]:g} s)")
    spread = np.ptp(np.diff(t))
    if period is None and spread <= 1e-6 * h:
        return StepData(t - t[0], u, y, source)
    grid = np.arange(t[0], t[-1] + 0.5 * h, h)
    idx = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 1)
    return StepData(grid - grid[0], u[idx], np.interp(grid, t, y), source)


def load_csv(path: Path, u_col: str = "q_cmd", y_col: str = "h2", t_col: str = "t") -> StepData:
    """A CSV with a header: tank-plant simulate's STATES.csv and hil's telemetry.csv have t, q_cmd and h2."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        header = list(reader.fieldnames or [])
        missing = [c for c in (t_col, u_col, y_col) if c not in header]
        if missing:
            raise IdentifyError(f"{path}: no column {', '.join(missing)}; the header has {', '.join(header)}")
        rows = list(reader)

    def col(name: str) -> np.ndarray:
        try:
            return np.array([float(r[name]) for r in rows], dtype=float)
        except ValueError as exc:
            raise IdentifyError(f"{path}: column {name}: {exc}") from None

    return _resample(col(t_col), col(u_col), col(y_col), None, str(path))


def load_lcmlog(path: Path, source: str = "status", build_dir: Path | None = None) -> StepData:
    """An LCM log: 'status' = what the controller saw (q_cmd, measured h2), 'truth' = the plant's (true_q_cmd,
    true_h2; only in HIL logs)."""
    from . import telemetry

    if source not in SOURCES:
        raise IdentifyError(f"source {source!r}: allowed: {', '.join(SOURCES)}")
    tel = telemetry.read_log(path, build_dir)
    if source == "truth":
        if not tel.has_truth:
            raise IdentifyError(f"{path}: the log has no plant truth (a real rig?): use the source 'status'")
        return _resample(tel["t"], tel["true_q_cmd"], tel["true_h2"], None, f"{path} (truth)")
    return _resample(tel["t"], tel["q_cmd"], tel["h2"], None, f"{path} (status)")


def load(path: Path, source: str = "status", u_col: str = "q_cmd", y_col: str = "h2") -> StepData:
    """By extension: .lcmlog (or an LCM log of any other name, when not .csv) or .csv."""
    if not path.is_file():
        raise IdentifyError(f"{path}: no such file")
    if path.suffix.lower() == ".csv":
        return load_csv(path, u_col, y_col)
    return load_lcmlog(path, source)


# ---- simulation ------------------------------------------------------------------------------------------------


def _state_space(kind: str, k: float, tau1: float, tau2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if kind == "fopdt":
        return np.array([[-1.0 / tau1]]), np.array([[k / tau1]]), np.array([[1.0]])
    a = np.array([[-1.0 / tau1, 0.0], [1.0 / tau2, -1.0 / tau2]])
    return a, np.array([[k / tau1], [0.0]]), np.array([[0.0, 1.0]])


def _expm_small(m: np.ndarray) -> np.ndarray:
    """e^M of a small matrix by scaling and squaring a degree-18 Taylor series (to round-off for these
    well-conditioned 2x2/3x3 cases); scipy.linalg.expm costs 20x more per call, and a fit makes hundreds."""
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0 else 0
    x = m / 2.0**squarings
    term = np.eye(m.shape[0])
    out = term.copy()
    for k in range(1, 19):
        term = term @ x / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def _gamma(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^(A tau), integral_0^tau e^(A s) ds B) from one matrix exponential of the augmented matrix."""
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a * tau
    m[:n, n:] = b * tau
    e = _expm_small(m)
    return e[:n, :n], e[:n, n:]


def _shift(v: np.ndarray, m: int) -> np.ndarray:
    out = np.zeros_like(v)
    if m < v.size:
        out[m:] = v[: v.size - m]
    return out


def simulate(kind: str, k: float, tau1: float, tau2: float, theta: float, du: np.ndarray, h: float) -> np.ndarray:
    """Response y (deviation) at the sample instants to the deviation input du held over each period h, from
    rest, with the dead time theta (any value >= 0)."""
    a, b, c = _state_space(kind, k, tau1, tau2)
    d = int(math.floor(theta / h + 1e-12))
    f = theta - d * h
    f = min(max(f, 0.0), h)
    phi, _ = _gamma(a, b, h)
    phi_hf, g_hf = _gamma(a, b, h - f)
    _, g_f = _gamma(a, b, f)
    # Over [t_k, t_k + f) the delayed input is du[k-d-1], over [t_k + f, t_k+1) du[k-d].
    g_early = phi_hf @ g_f
    g_late = g_hf
    zero = np.zeros((1, 1))
    y = np.zeros(du.size)
    for g, m in ((g_early, d + 1), (g_late, d)):
        if not np.any(g):
            continue
        num, den = scipy.signal.ss2tf(phi, g, c, zero)
        y += scipy.signal.lfilter(np.asarray(num[0], dtype=float), den, _shift(du, m))
    return y


# ---- fit ---------------------------------------------------------------------------------------------------


def _quality(y: np.ndarray, ym: np.ndarray, h: float) -> FitQuality:
    res = y - ym
    ss_res = float(np.sum(res**2))
    dev = y - np.mean(y)
    ss_tot = float(np.sum(dev**2))
    span = float(np.ptp(y))
    return FitQuality(
        r2=1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan"),
        nrmse=math.sqrt(ss_res / y.size) / span if span > 0 else float("nan"),
        fit_percent=100.0 * (1.0 - math.sqrt(ss_res) / math.sqrt(ss_tot)) if ss_tot > 0 else float("nan"),
        residual_std_cm=float(np.std(res)),
        n_samples=int(y.size),
        sample_period_s=h,
    )


def _initial_guess(data: StepData) -> tuple[float, float, float]:
    """K, tau, theta from the largest input change: final/initial levels, 5 % and 63 % crossing times."""
    du = data.u - data.u[0]
    jumps = np.abs(np.diff(data.u))
    k_step = int(np.argmax(jumps)) + 1
    step = float(data.u[k_step] - data.u[k_step - 1])
    if abs(step) <= 0 or np.ptp(du) <= 0:
        raise IdentifyError(f"{data.source}: the input never changes: nothing to identify")
    t_step = float(data.t[k_step])
    # The end of the first input level after the step (or the record).
    later = np.nonzero(jumps[k_step:] > 0.05 * abs(step))[0]
    k_end = k_step + int(later[0]) if later.size else data.t.size - 1
    n_tail = max(3, (k_end - k_step) // 10)
    y0 = float(np.mean(data.y[max(0, k_step - n_tail) : k_step])) if k_step > 0 else float(data.y[0])
    y1 = float(np.mean(data.y[max(k_step, k_end - n_tail) : k_end + 1]))
    gain = (y1 - y0) / step if abs(y1 - y0) > 0 else 1.0
    frac = (data.y[k_step : k_end + 1] - y0) / (y1 - y0) if abs(y1 - y0) > 0 else np.zeros(1)
    tt = data.t[k_step : k_end + 1] - t_step

    def crossing(level: float) -> float:
        hit = np.nonzero(frac >= level)[0]
        return float(tt[hit[0]]) if hit.size else float(tt[-1]) * level

    theta = max(0.0, crossing(0.05) - 0.05 * crossing(0.632))
    tau = max(crossing(0.632) - theta, 2.0 * data.period_s)
    return gain, tau, theta


def fit(data: StepData, kind: str) -> Model:
    """Least-squares FOPDT or SOPDT model of y against u (both taken as deviations from the first sample)."""
    if kind not in KINDS:
        raise IdentifyError(f"kind {kind!r}: allowed: {', '.join(KINDS)}")
    h = data.period_s
    du = data.u - data.u[0]
    k0, tau0, theta0 = _initial_guess(data)
    t_span = float(data.t[-1] - data.t[0])
    theta_max = 0.5 * t_span
    tau_min = 0.05 * h

    def unpack(p: np.ndarray) -> tuple[float, float, float, float, float]:
        if kind == "fopdt":
            return float(p[0]), float(p[1]), 0.0, float(p[2]), float(p[3])
        return float(p[0]), float(p[1]), float(p[2]), float(p[3]), float(p[4])

    def residual(p: np.ndarray) -> np.ndarray:
        k, tau1, tau2, theta, y0 = unpack(p)
        return np.asarray(simulate(kind, k, tau1, max(tau2, tau_min), theta, du, h) + y0 - data.y)

    y0 = float(data.y[0])
    if kind == "fopdt":
        starts = [np.array([k0, tau0, theta0, y0])] + [
            np.array([k0, tau0 * a, theta0 * b, y0]) for a, b in ((0.7, 1.5), (1.4, 0.5))
        ]
        lo = [-np.inf, tau_min, 0.0, -np.inf]
        hi = [np.inf, 100.0 * t_span, theta_max, np.inf]
    else:
        first = fit(data, "fopdt")
        tf, thf = first.tau1_s, first.dead_time_s
        starts = [
            np.array([first.gain_cm_per_cm3s, a * tf, b * tf, c * thf, first.y0_cm])
            for a, b, c in ((0.8, 0.2, 0.5), (0.6, 0.4, 0.2), (0.9, 0.1, 0.8), (0.5, 0.5, 0.1))
        ]
        lo = [-np.inf, tau_min, tau_min, 0.0, -np.inf]
        hi = [np.inf, 100.0 * t_span, 100.0 * t_span, theta_max, np.inf]
    best: scipy.optimize.OptimizeResult | None = None
    for p0 in starts:
        p0 = np.clip(p0, lo, hi)
        r = scipy.optimize.least_squares(residual, p0, bounds=(lo, hi), x_scale="jac", xtol=1e-12, ftol=1e-12)
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None
    k, tau1, tau2, theta, y0f = unpack(best.x)
    if kind == "sopdt" and tau2 > tau1:
        tau1, tau2 = tau2, tau1
    ym = simulate(kind, k, tau1, max(tau2, tau_min), theta, du, h) + y0f
    return Model(
        kind=kind,
        gain_cm_per_cm3s=k,
        tau1_s=tau1,
        tau2_s=tau2 if kind == "sopdt" else 0.0,
        dead_time_s=theta,
        u0_cm3s=float(data.u[0]),
        y0_cm=y0f,
        fit=_quality(data.y, ym, h),
        note=f"least-squares fit to {data.source}" if data.source else "least-squares fit",
    )


def model_response(model: Model, data: StepData) -> np.ndarray:
    """The model's y (absolute, cm) on the record's input."""
    du = data.u - data.u[0]
    tau2 = max(model.tau2_s, 0.05 * data.period_s)
    y0 = model.y0_cm if math.isfinite(model.y0_cm) else float(data.y[0])
    return simulate(model.kind, model.gain_cm_per_cm3s, model.tau1_s, tau2, model.dead_time_s, du, data.period_s) + y0


# ---- outputs ---------------------------------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    return json.dumps(str(v))


def to_toml(model: Model) -> str:
    """The model as TOML (flat keys, then a [fit] table)."""
    d = model.to_dict()
    fitd = d.pop("fit", None)
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if v is not None and not isinstance(v, dict | list)]
    if isinstance(fitd, dict):
        lines += ["", "[fit]"] + [f"{k} = {_toml_value(v)}" for k, v in fitd.items() if v is not None]
    return "\n".join(lines) + "\n"


def save(model: Model, path: Path) -> None:
    """JSON, or TOML when path ends in .toml."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".toml":
        path.write_text(to_toml(model))
    else:
        path.write_text(json.dumps(model.to_dict(), indent=2) + "\n")


def plot(data: StepData, models: Sequence[Model], path: Path) -> None:
    """Data against each model's response, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_u, ax_r) = plt.subplots(3, 1, figsize=(9, 8), sharex=True, height_ratios=[3, 1, 1.3])
    ax.plot(data.t, data.y, ".", ms=2, color="0.5", label="data")
    for m in models:
        ym = model_response(m, data)
        q = m.fit
        lab = f"{m.kind.upper()} K={m.gain_cm_per_cm3s:.4g} tau1={m.tau1_s:.3g}"
        if m.kind == "sopdt":
            lab += f" tau2={m.tau2_s:.3g}"
        lab += f" theta={m.dead_time_s:.3g} s" + (f" (R2={q.r2:.4f})" if q else "")
        ax.plot(data.t, ym, lw=1.5, label=lab)
        ax_r.plot(data.t, data.y - ym, lw=0.8, label=m.kind.upper())
    ax.set_ylabel("H2 (cm)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax_u.step(data.t, data.u, where="post", color="k", lw=1)
    ax_u.set_ylabel("q_cmd (cm^3/s)")
    ax_u.grid(True, alpha=0.3)
    ax_r.set_ylabel("residual (cm)")
    ax_r.set_xlabel("t (s)")
    ax_r.legend(fontsize=8)
    ax_r.grid(True, alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def bump_input_csv(path: Path, q0: float, dq: float, t_step: float, duration: float) -> None:
    """A command file for `tank-plant simulate`: q0 until t_step, then q0 + dq until duration (s)."""
    path.write_text(f"t,q_cmd\n0,{q0!r}\n{t_step!r},{q0 + dq!r}\n{duration!r},{q0 + dq!r}\n")


def summary(model: Model) -> str:
    q = model.fit
    parts = [f"{model.kind.upper()}: K = {model.gain_cm_per_cm3s:.5g} cm per cm^3/s, tau1 = {model.tau1_s:.5g} s"]
    if model.kind == "sopdt":
        parts.append(f"tau2 = {model.tau2_s:.5g} s")
    parts.append(f"theta = {model.dead_time_s:.5g} s")
    text = ", ".join(parts)
    if q is not None:
        text += (
            f"; R^2 = {q.r2:.5f}, NRMSE = {q.nrmse:.4g}, fit = {q.fit_percent:.2f} %, "
            f"residual std = {q.residual_std_cm:.4g} cm ({q.n_samples} samples at {q.sample_period_s:g} s)"
        )
    return text
