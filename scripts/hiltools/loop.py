"""Loop analysis of the level loop on the linearised rig: margins, Ms, bandwidth, Bode and Nyquist (docs/tuning.md).

The loop is the sampled one the controller runs: the plant q_cmd -> H2 of ``tank-plant linearize --json`` (pump
lag included) behind a zero-order hold of the control period h, with the tank-2 sensor's delay (any value, not
only whole periods: the delayed input is split inside the period and integrated exactly), and the discrete PID
of controller/algorithms/pid.h seen from the measurement:

    C(z) = Kp + Ki h z/(z - 1) + Kd (z - 1) / ((Tf + h) z - Tf)          (backward Euler, filtered derivative)

The setpoint weights b and c and the choice of derivative on error or on measurement only change how the
setpoint enters; the feedback path from y is the same C(z) for all of them, so they do not change any figure
here. Output limits, rate limits and anti-windup are not in a linear loop either.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg  # type: ignore[import-untyped]
import scipy.optimize  # type: ignore[import-untyped]
import scipy.signal  # type: ignore[import-untyped]

from . import config_doc, lcmtypes

REPO = lcmtypes.REPO
FUZZY_HEADER = REPO / "controller" / "algorithms" / "fuzzy_pid.h"

Response = Callable[[np.ndarray], np.ndarray]


class LoopError(ValueError):
    """A controller or plant the analysis cannot use; the message says why."""


@dataclass(frozen=True)
class Pid:
    """Parallel gains (cm^3/s per cm, per cm s, per cm/s), derivative filter Tf (s), period h (s)."""

    name: str
    kp: float
    ki: float
    kd: float
    tf_s: float
    h_s: float


@dataclass(frozen=True)
class Margins:
    stable: bool  # closed loop (all poles inside the unit circle, or the caller's verdict)
    gain_margin: float  # inf when the phase never crosses -180 degrees
    gain_margin_db: float
    w180_rad_s: float  # nan without a phase crossover
    phase_margin_deg: float  # nan without a gain crossover
    wc_rad_s: float
    delay_margin_s: float  # phase margin / wc: the extra delay the loop tolerates
    ms: float  # max |S|
    w_ms_rad_s: float
    mt: float  # max |T|
    bandwidth_rad_s: float  # first frequency where |S| reaches 1/sqrt(2) from below (Skogestad's wB)


# ---- plant -------------------------------------------------------------------------------------------------


def linearize(h2_cm: float, build_dir: Path | None = None, sets: list[str] | None = None) -> dict[str, Any]:
    """``tank-plant linearize --h2 CM --json`` of the build tree, parsed."""
    build = (build_dir or lcmtypes.default_build_dir()).resolve()
    exe = build / "bin" / "tank-plant"
    if not exe.is_file():
        raise LoopError(f"{exe}: not built (cmake --build build)")
    cmd = [str(exe), "linearize", "--h2", repr(h2_cm), "--json"]
    for s in sets or []:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise LoopError(r.stderr.strip() or f"tank-plant linearize failed with status {r.returncode}")
    data: dict[str, Any] = json.loads(r.stdout)
    return data


def _realisation(num: list[float], den: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    a, b, c, d = scipy.signal.tf2ss(num, den)
    if abs(float(d.ravel()[0])) > 0:
        raise LoopError("the plant must be strictly proper")
    return np.asarray(a), np.asarray(b), np.asarray(c), float(d.ravel()[0])


def _hold(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a * tau
    m[:n, n:] = b * tau
    e = scipy.linalg.expm(m)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class DiscretePlant:
    """ZOH sampling of num/den e^(-delay s) at period h: G(z) = C (zI - Phi)^-1 (G1 z^-(d+1) + G2 z^-d)."""

    phi: np.ndarray
    g1: np.ndarray
    g2: np.ndarray
    c: np.ndarray
    d: int
    h: float

    def response(self, w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * np.asarray(w, dtype=float) * self.h)
        n = self.phi.shape[0]
        out = np.empty(z.size, dtype=complex)
        eye = np.eye(n)
        for i, zi in enumerate(z):
            rhs = (self.g1 * zi ** (-(self.d + 1)) + self.g2 * zi ** (-self.d)).ravel()
            x = np.linalg.solve(zi * eye - self.phi, rhs)
            out[i] = complex((self.c @ x)[0])
        return out

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator in z (highest power first)."""
        zero = np.zeros((1, 1))
        n1, den = scipy.signal.ss2tf(self.phi, self.g1, self.c, zero)
        n2, _ = scipy.signal.ss2tf(self.phi, self.g2, self.c, zero)
        num = np.polyadd(np.asarray(n1[0]), np.polymul(np.asarray(n2[0]), [1.0, 0.0]))
        den_z = np.polymul(np.asarray(den), np.concatenate(([1.0], np.zeros(self.d + 1))))
        return np.trim_zeros(np.real(num), "f"), np.real(den_z)


def discrete_plant(num: list[float], den: list[float], delay_s: float, h: float) -> DiscretePlant:
    a, b, c, _ = _realisation(num, den)
    d = int(math.floor(delay_s / h + 1e-9))
    f = min(max(delay_s - d * h, 0.0), h)
    phi, _ = _hold(a, b, h)
    phi_hf, g_hf = _hold(a, b, h - f)
    _, g_f = _hold(a, b, f)
    return DiscretePlant(phi, phi_hf @ g_f, g_hf, c, d, h)


# ---- controller ----------------------------------------------------------------------------------------------


def pid_response(c: Pid, w: np.ndarray) -> np.ndarray:
    z = np.exp(1j * np.asarray(w, dtype=float) * c.h_s)
    out = c.kp + c.ki * c.h_s * z / (z - 1.0) + c.kd * (z - 1.0) / ((c.tf_s + c.h_s) * z - c.tf_s)
    return np.asarray(out)


def pid_polynomials(c: Pid) -> tuple[np.ndarray, np.ndarray]:
    """C(z) = N/D in z, highest power first (no integrator pole when Ki = 0)."""
    dfilt = np.array([c.tf_s + c.h_s, -c.tf_s])
    zm1 = np.array([1.0, -1.0])
    if c.ki > 0:
        den = np.polymul(zm1, dfilt)
        num = np.polyadd(
            np.polyadd(c.kp * den, c.ki * c.h_s * np.polymul([1.0, 0.0], dfilt)), c.kd * np.polymul(zm1, zm1)
        )
    else:
        den = dfilt
        num = np.polyadd(c.kp * dfilt, c.kd * zm1)
    return num, den


def closed_loop_stable(c: Pid, plant: DiscretePlant) -> bool:
    nc, dc = pid_polynomials(c)
    npl, dp = plant.polynomials()
    char = np.polyadd(np.polymul(dc, dp), np.polymul(nc, npl))
    roots = np.roots(np.trim_zeros(char, "f"))
    return bool(np.all(np.abs(roots) < 1.0 - 1e-12))


# ---- margins -------------------------------------------------------------------------------------------------


def _refine(f: Callable[[float], float], a: float, b: float) -> float:
    fa, fb = f(a), f(b)
    if fa == 0:
        return a
    if fa * fb > 0:
        return 0.5 * (a + b)
    return float(scipy.optimize.brentq(f, a, b, xtol=1e-14, rtol=1e-12))


def margins(loop: Response, w: np.ndarray, stable: bool = True) -> Margins:
    """Margins of the loop transfer function loop(w) on the increasing grid w (rad/s)."""
    w = np.asarray(w, dtype=float)
    g = loop(w)
    mag = np.abs(g)
    s = 1.0 / np.abs(1.0 + g)
    t = mag * s
    # Phase crossovers: L crosses the negative real axis.
    gms: list[tuple[float, float]] = []
    im = g.imag
    for i in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]:
        if g.real[i] < 0 or g.real[i + 1] < 0:
            wx = _refine(lambda x: float(loop(np.array([x]))[0].imag), w[i], w[i + 1])
            lx = loop(np.array([wx]))[0]
            if lx.real < 0:
                gms.append((1.0 / abs(lx), wx))
    gm, w180 = min(gms) if gms else (math.inf, math.nan)
    # Gain crossovers: |L| = 1.
    pms: list[tuple[float, float]] = []
    for i in np.nonzero(np.sign(mag[:-1] - 1) * np.sign(mag[1:] - 1) < 0)[0]:
        wx = _refine(lambda x: float(abs(loop(np.array([x]))[0])) - 1.0, w[i], w[i + 1])
        pm = 180.0 + math.degrees(float(np.angle(loop(np.array([wx]))[0])))
        pm = (pm + 180.0) % 360.0 - 180.0
        pms.append((pm, wx))
    if pms:
        pm_deg, wc = min(pms)
        dm = min(math.radians(p) / x for p, x in pms)
    else:
        pm_deg, wc, dm = math.nan, math.nan, math.inf
    k: int = int(np.argmax(s))
    ms, w_ms = float(s[k]), float(w[k])
    if 0 < k < w.size - 1:
        r = scipy.optimize.minimize_scalar(
            lambda x: -float(1.0 / abs(1.0 + loop(np.array([x]))[0])),
            bounds=(float(w[k - 1]), float(w[k + 1])),
            method="bounded",
            options={"xatol": 1e-10 * float(w[k])},
        )
        if -r.fun > ms:
            ms, w_ms = float(-r.fun), float(r.x)
    below = np.nonzero(s >= 1.0 / math.sqrt(2.0))[0]
    wb = math.nan
    if below.size and below[0] > 0:
        j = int(below[0])
        wb = _refine(lambda x: float(1.0 / abs(1.0 + loop(np.array([x]))[0])) - 1.0 / math.sqrt(2.0), w[j - 1], w[j])
    return Margins(
        stable=stable,
        gain_margin=gm,
        gain_margin_db=20.0 * math.log10(gm) if math.isfinite(gm) else math.inf,
        w180_rad_s=w180,
        phase_margin_deg=pm_deg,
        wc_rad_s=wc,
        delay_margin_s=dm,
        ms=ms,
        w_ms_rad_s=w_ms,
        mt=float(np.max(t)),
        bandwidth_rad_s=wb,
    )


def frequency_grid(h_s: float, n: int = 4000) -> np.ndarray:
    """1e-4 rad/s up to just below the Nyquist frequency pi/h."""
    return np.logspace(-4, math.log10(0.999 * math.pi / h_s), n)


def analyse(c: Pid, plant: DiscretePlant) -> Margins:
    def loop(w: np.ndarray) -> np.ndarray:
        return np.asarray(pid_response(c, w) * plant.response(w))

    return margins(loop, frequency_grid(c.h_s), closed_loop_stable(c, plant))


# ---- controllers from configuration --------------------------------------------------------------------------


def _num(keys: dict[str, str], name: str) -> float:
    if name in keys:
        try:
            return float(keys[name])
        except ValueError:
            raise LoopError(f"{name} = {keys[name]!r}: not a number") from None
    return config_doc.default_number("controller", name)


def pid_from_keys(name: str, keys: dict[str, str]) -> Pid:
    """The PID of a controller configuration (missing keys take the controller's defaults: Table II)."""
    kp, ki, kd = _num(keys, "pid.kp"), _num(keys, "pid.ki"), _num(keys, "pid.kd")
    n = _num(keys, "pid.filter_n")
    tf = kd / kp / n if n > 0 and kp > 0 else 0.0
    return Pid(name, kp, ki, kd, tf, _num(keys, "time.period"))


def fuzzy_deriv_filter_s() -> float:
    """FUZZY_PID_DERIV_FILTER_S of controller/algorithms/fuzzy_pid.h: the fuzzy PID's fixed derivative filter."""
    m = re.search(r"#define\s+FUZZY_PID_DERIV_FILTER_S\s+([0-9.eE+-]+)", FUZZY_HEADER.read_text())
    if not m:
        raise LoopError(f"{FUZZY_HEADER}: no FUZZY_PID_DERIV_FILTER_S (has the fuzzy PID changed?)")
    return float(m.group(1))


def _fis_path(keys: dict[str, str]) -> Path:
    name = keys.get("fuzzy.fis", config_doc.key("controller", "fuzzy.fis").default)
    p = Path(name)
    if not p.is_file() and (REPO / name).is_file():
        p = REPO / name
    if not p.is_file():
        raise LoopError(f"fuzzy.fis = {name}: no such file")
    return p


def _fis_ranges(path: Path) -> list[tuple[float, float]]:
    """The Range of each [InputN] section of a .fis file."""
    ranges: list[tuple[float, float]] = []
    section = ""
    for line in path.read_text().splitlines():
        line = line.strip()
        if line.startswith("["):
            section = line
        elif section.startswith("[Input") and line.startswith("Range="):
            lo, hi = line.split("=", 1)[1].strip("[] ").split()
            ranges.append((float(lo), float(hi)))
    if len(ranges) != 2:
        raise LoopError(f"{path}: expected two inputs (E, CE), found {len(ranges)}")
    return ranges


def fuzzy_gains(keys: dict[str, str], build_dir: Path | None = None, n: int = 41) -> dict[str, Any]:
    """The fuzzy PID's gains at rest (E = CE = 0) and their range over the FIS input grid (n x n points over the
    universes, scaled back by ge, gce), from ``tank-controller fuzzy-eval``; Ki floored at fuzzy.ki_min."""
    build = (build_dir or lcmtypes.default_build_dir()).resolve()
    exe = build / "bin" / "tank-controller"
    if not exe.is_file():
        raise LoopError(f"{exe}: not built (cmake --build build)")
    fis = _fis_path(keys)
    (e_lo, e_hi), (c_lo, c_hi) = _fis_ranges(fis)
    pts = [(0.0, 0.0)] + [(e, c) for e in np.linspace(e_lo, e_hi, n) for c in np.linspace(c_lo, c_hi, n)]
    text = "".join(f"{float(e)!r} {float(c)!r}\n" for e, c in pts)
    r = subprocess.run(
        [str(exe), "fuzzy-eval", "--fis", str(fis)], input=text, capture_output=True, text=True, check=False
    )
    if r.returncode != 0:
        raise LoopError(f"fuzzy-eval: {r.stderr.strip()}")
    vals = np.array([[float(x) for x in line.split()] for line in r.stdout.splitlines() if line.strip()])
    if vals.shape != (len(pts), 3):
        raise LoopError(f"fuzzy-eval printed {vals.shape} values for {len(pts)} input vectors")
    ki_min = _num(keys, "fuzzy.ki_min")
    vals[:, 1] = np.maximum(vals[:, 1], ki_min)
    grid = vals[1:]
    return {
        "fis": str(fis),
        "rest": tuple(float(x) for x in vals[0]),
        "min": tuple(float(x) for x in grid.min(axis=0)),
        "max": tuple(float(x) for x in grid.max(axis=0)),
        "points": int(grid.shape[0]),
    }


def fuzzy_pids(keys: dict[str, str], build_dir: Path | None = None) -> tuple[list[Pid], dict[str, Any]]:
    """The rest gains and the 8 corners of the scheduled (Kp, Ki, Kd) box, with the fixed derivative filter."""
    g = fuzzy_gains(keys, build_dir)
    h = _num(keys, "time.period")
    tf = fuzzy_deriv_filter_s()
    kp0, ki0, kd0 = g["rest"]
    pids = [Pid("fuzzy rest", kp0, ki0, kd0, tf, h)]
    for ip, pn in enumerate(("Kp-", "Kp+")):
        for ii, iname in enumerate(("Ki-", "Ki+")):
            for idd, dn in enumerate(("Kd-", "Kd+")):
                kp = g["max" if ip else "min"][0]
                ki = g["max" if ii else "min"][1]
                kd = g["max" if idd else "min"][2]
                pids.append(Pid(f"fuzzy {pn}{iname}{dn}", kp, ki, kd, tf, h))
    return pids, g


# ---- plots ---------------------------------------------------------------------------------------------------


def plot(results: list[tuple[Pid, Margins]], plant: DiscretePlant, out_dir: Path, title: str) -> list[Path]:
    """bode.png and nyquist.png with every controller's loop."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    h = results[0][0].h_s
    w = frequency_grid(h, 1500)
    gp = plant.response(w)
    fig, (am, ap) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    fig2, ax = plt.subplots(figsize=(7, 7))
    for c, m in results:
        g = pid_response(c, w) * gp
        lab = f"{c.name}: Ms {m.ms:.2f}, PM {m.phase_margin_deg:.0f} deg, GM {m.gain_margin:.2f}"
        am.loglog(w, np.abs(g), label=lab)
        ap.semilogx(w, np.degrees(np.unwrap(np.angle(g))))
        ax.plot(g.real, g.imag, label=lab)
    am.axhline(1.0, color="k", lw=0.5)
    ap.axhline(-180.0, color="k", lw=0.5)
    am.set_ylabel("|L|")
    ap.set_ylabel("phase L (deg)")
    ap.set_xlabel("w (rad/s)")
    am.legend(fontsize=7)
    am.set_title(title)
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    th = np.linspace(0, 2 * math.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k:", lw=0.5)
    ms_max = max(m.ms for _, m in results)
    r = 1.0 / ms_max
    ax.plot(-1 + r * np.cos(th), r * np.sin(th), "r--", lw=0.7, label=f"1/Ms circle of the largest Ms ({ms_max:.2f})")
    ax.plot([-1], [0], "r+")
    ax.set_xlim(-3, 1)
    ax.set_ylim(-3, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    paths = [out_dir / "bode.png", out_dir / "nyquist.png"]
    fig.tight_layout()
    fig.savefig(paths[0], dpi=120)
    fig2.tight_layout()
    fig2.savefig(paths[1], dpi=120)
    plt.close(fig)
    plt.close(fig2)
    return paths


def table(results: list[tuple[Pid, Margins]]) -> str:
    head = (
        f"{'controller':<22} {'Kp':>8} {'Ki':>7} {'Kd':>8} {'Tf s':>6} {'stable':>6} {'GM':>6} {'GM dB':>6} "
        f"{'PM deg':>7} {'wc':>7} {'DM s':>6} {'Ms':>5} {'Mt':>5} {'wB':>7}"
    )
    lines = [head]
    for c, m in results:
        lines.append(
            f"{c.name:<22} {c.kp:8.4g} {c.ki:7.4g} {c.kd:8.4g} {c.tf_s:6.3g} {'yes' if m.stable else 'NO':>6} "
            f"{m.gain_margin:6.3g} {m.gain_margin_db:6.3g} {m.phase_margin_deg:7.3g} {m.wc_rad_s:7.3g} "
            f"{m.delay_margin_s:6.3g} {m.ms:5.3g} {m.mt:5.3g} {m.bandwidth_rad_s:7.3g}"
        )
    return "\n".join(lines)


def to_json(results: list[tuple[Pid, Margins]], extra: dict[str, Any]) -> str:
    def clean(d: dict[str, Any]) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}

    rows = [{"controller": asdict(c), "margins": clean(asdict(m))} for c, m in results]
    return json.dumps({**extra, "loops": rows}, indent=2)
