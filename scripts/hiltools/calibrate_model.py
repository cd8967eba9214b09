"""The plant model ``hil calibrate`` fits: the emulator's nonlinear equations (docs/plant_model.md section 1), the
pump's delivered-flow curve and the sensors' delays, simulated for many parameter sets at once.

    A1 dH1/dt = Qp - a1 r(H1) - a3 r(H1 - H2)
    A2 dH2/dt = a3 r(H1 - H2) - a2 r(H2)
    Tc dQp/dt = clamp(f(u), 0, Qmax) - Qp           u: the command, held over each sample (zero-order hold)
    y1(t) = H1(t - d1),  y2(t) = H2(t - d2)         the readings

f is the pump curve (``PumpCurve``): gain, gain and dead band, or piecewise linear. How it is integrated, and why
it is exact enough (the test ``test_simulator_matches_solve_ivp`` checks it against scipy's solve_ivp):

- Qp is linear in f(u): its exact zero-order-hold discretisation at the sample period (scipy.signal.lfilter) gives
  Qp at every sample and the exact pumped volume over every sample, for any command.
- The levels take classical RK4 steps of ``step_s`` (a whole number of samples, default 0.1 s; the tanks' time
  constants are 3-20 s) with the pump flow of each step replaced by its exact mean over the step, so every step
  pumps exactly the right volume.
- Between the steps the levels are cubic Hermite interpolants, and H1 gets the exact correction for the pump flow's
  variation inside the step (its integral minus the mean's), so a reading at any delayed time t - d is the
  integrated trajectory's, with an error far below the sensors' 0.01 cm resolution.

r(x) = x (x^2 + eps^2)^(-1/4), smooth at 0 and sign(x) sqrt(|x|) to 0.3 % for |x| >= 10 eps (the emulator regularises
inside |x| < h_eps = 1e-3 cm with another C1 curve; data at levels or level differences below 0.01 cm carry no
information for a calibration anyway).

Every array of parameters has shape (K,): K parameter sets are simulated together (the finite-difference Jacobian,
the screening of starting points), which costs about as much as one, since the time loop is the expense.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter  # type: ignore[import-untyped]

EPS_CM = 1e-3  # regularisation head of r(x), cm (the emulator's model.h_eps default)


@dataclass(frozen=True)
class PumpCurve:
    """Delivered flow (cm^3/s, before the lag) for a command u (cm^3/s).

    kind "gain": f = g u; "deadband": f = g max(u - d, 0) (the drive delivers nothing up to d, then g per unit above
    it); "pwl": linear interpolation through (knots[i], values[i]), extended linearly beyond the end knots and never
    below 0."""

    kind: str
    knots: tuple[float, ...] = ()

    def names(self) -> tuple[str, ...]:
        if self.kind == "gain":
            return ("pump_gain",)
        if self.kind == "deadband":
            return ("pump_gain", "dead_band")
        if self.kind == "pwl":
            return tuple(f"pump_q{i}" for i in range(len(self.knots)))
        raise ValueError(f"pump curve '{self.kind}' is not allowed; allowed: gain, deadband, pwl")

    def flow(self, u: np.ndarray, p: dict[str, np.ndarray]) -> np.ndarray:
        """f(u) for K parameter sets: u (N,), p[name] (K,); returns (K, N)."""
        if self.kind == "gain":
            out: np.ndarray = p["pump_gain"][:, None] * u[None, :]
            return out
        if self.kind == "deadband":
            g = p["pump_gain"][:, None]
            d = p["dead_band"][:, None]
            out = g * np.maximum(u[None, :] - d, 0.0)
            return out
        x = np.asarray(self.knots, dtype=float)
        v = np.stack([p[n] for n in self.names()], axis=1)  # (K, M)
        # Segment of each command (the end segments extended), then the line through its two knots.
        seg = np.clip(np.searchsorted(x, u) - 1, 0, x.size - 2)
        x0, x1 = x[seg], x[seg + 1]
        w = (u - x0) / (x1 - x0)
        out = np.maximum(v[:, seg] + w[None, :] * (v[:, seg + 1] - v[:, seg]), 0.0)
        return out


@dataclass(frozen=True)
class Grid:
    """One record's sampling: n samples every dt_s from t=0; the command u[k] holds over [k dt, (k+1) dt)."""

    u: np.ndarray  # (n,) command, cm^3/s
    dt_s: float
    step_s: float  # RK4 step, a whole number of samples

    @property
    def n(self) -> int:
        return int(self.u.size)

    @property
    def m(self) -> int:
        return max(1, int(round(self.step_s / self.dt_s)))


def _r(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = x / np.sqrt(np.sqrt(x * x + EPS_CM * EPS_CM))
    return out


def _rhs(
    h1: np.ndarray, h2: np.ndarray, q: np.ndarray, a1: np.ndarray, a2: np.ndarray, a3: np.ndarray,
    inv1: np.ndarray, inv2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    q12 = a3 * _r(h1 - h2)
    return (q - a1 * _r(h1) - q12) * inv1, (q12 - a2 * _r(h2)) * inv2


@dataclass
class Trajectory:
    """The simulated levels of K parameter sets on the RK4 grid, with what the interpolation needs.

    Tank 1 is stored as G = H1 - V/A1 (V: the volume pumped since t = 0, exact at every sample): G's derivative holds
    only the outflows, which are smooth, while the pump flow's kinks at each command change are all in V. So a cubic
    Hermite interpolant of G plus the exact V/A1 is accurate inside a step, wherever the command changes."""

    h: np.ndarray  # (2, K, J+1) G and H2 at the step nodes
    d: np.ndarray  # (2, K, J+1) their time derivatives there
    vol: np.ndarray  # (K, n+1) pumped volume at each sample instant, cm^3
    qp: np.ndarray  # (K, n+1) pump flow at each sample instant, cm^3/s
    inv_a1: np.ndarray  # (K,)
    dt_s: float
    step_s: float

    def levels_at(self, t: np.ndarray, tank: int) -> np.ndarray:
        """H of tank 0 or 1 at times t (K, N) within [0, J step_s]."""
        j_max = self.h.shape[2] - 1
        s = t / self.step_s
        j = np.clip(np.floor(s).astype(np.int64), 0, j_max - 1)
        tau = s - j
        hk = self.h[tank]
        dk = self.d[tank]
        y0 = np.take_along_axis(hk, j, axis=1)
        y1 = np.take_along_axis(hk, j + 1, axis=1)
        d0 = np.take_along_axis(dk, j, axis=1) * self.step_s
        d1 = np.take_along_axis(dk, j + 1, axis=1) * self.step_s
        tau2 = tau * tau
        tau3 = tau2 * tau
        out: np.ndarray = (
            (2 * tau3 - 3 * tau2 + 1) * y0
            + (tau3 - 2 * tau2 + tau) * d0
            + (-2 * tau3 + 3 * tau2) * y1
            + (tau3 - tau2) * d1
        )
        if tank == 0:
            n_max = self.vol.shape[1] - 1
            fs = t / self.dt_s
            i = np.clip(np.floor(fs).astype(np.int64), 0, n_max - 1)
            w = fs - i
            v0 = np.take_along_axis(self.vol, i, axis=1)
            v1 = np.take_along_axis(self.vol, i + 1, axis=1)
            q0 = np.take_along_axis(self.qp, i, axis=1)
            q1 = np.take_along_axis(self.qp, i + 1, axis=1)
            # Inside a sample: the chord plus the curvature term of the (nearly linear) flow between its ends.
            vt = v0 + w * (v1 - v0) + 0.5 * w * (1.0 - w) * self.dt_s * (q0 - q1)
            out = out + vt * self.inv_a1[:, None]
        return out


def simulate(grid: Grid, p: dict[str, np.ndarray], curve: PumpCurve, qmax: float, x0: np.ndarray) -> Trajectory:
    """Integrates K parameter sets: p holds a1, a2, a3, area1, area2, tc and the curve's parameters, each (K,);
    x0 (K, 3) the state H1, H2, Qp at t = 0."""
    n, m, dt = grid.n, grid.m, grid.dt_s
    k = x0.shape[0]
    j_steps = -(-n // m)
    u = np.concatenate([grid.u, np.full(j_steps * m - n, grid.u[-1] if n else 0.0)])
    v = np.clip(curve.flow(u, p), 0.0, qmax)  # (K, J m)
    qp = np.empty((k, u.size + 1))
    vol = np.zeros((k, u.size + 1))
    tc = p["tc"]
    for i in range(k):
        a = float(np.exp(-dt / tc[i]))
        q_end = lfilter([1.0 - a], [1.0, -a], v[i], zi=[a * x0[i, 2]])[0]
        qp[i, 0] = x0[i, 2]
        qp[i, 1:] = q_end
        # Exact volume over each sample: v dt + (Qp_start - v) Tc (1 - a).
        vol[i, 1:] = np.cumsum(v[i] * dt + (qp[i, :-1] - v[i]) * tc[i] * (1.0 - a))
    qmean = (vol[:, m::m] - vol[:, :-1:m][:, :j_steps]) / (m * dt)
    # Pump flow at each step's start, middle and end; the stages see it, shifted by the step's difference between
    # Simpson's rule and the exact volume, so that each step pumps exactly the right volume.
    mid = m // 2
    q_start = qp[:, 0 : j_steps * m : m]
    q_end = qp[:, m : j_steps * m + 1 : m]
    if m % 2 == 0:
        q_mid = qp[:, mid : j_steps * m : m]
    else:
        q_mid = 0.5 * (qp[:, mid : j_steps * m : m] + qp[:, mid + 1 : j_steps * m + 1 : m])
    shift = qmean - (q_start + 4.0 * q_mid + q_end) / 6.0
    a1, a2, a3 = p["a1"], p["a2"], p["a3"]
    inv1, inv2 = 1.0 / p["area1"], 1.0 / p["area2"]
    h_step = m * dt
    # The time loop is the cost: every stage works on stacked arrays, with few numpy calls per stage.
    coef = np.stack([a1, a2, a3])  # (3, K)
    inv = np.stack([inv1, inv2])  # (2, K)
    mix = np.array([[-1.0, 0.0, -1.0], [0.0, -1.0, 1.0]])  # outflows and the connection into dH/dt
    qs = np.ascontiguousarray((q_start + shift).T)  # (J, K)
    qm = np.ascontiguousarray((q_mid + shift).T)
    qe = np.ascontiguousarray((q_end + shift).T)
    hh = np.empty((j_steps + 1, 2, k))
    x = np.empty((3, k))
    tmp = np.empty((3, k))
    eps2 = EPS_CM * EPS_CM

    def rhs(h: np.ndarray, q: np.ndarray) -> np.ndarray:
        x[:2] = h
        np.subtract(h[0], h[1], out=x[2])
        np.multiply(x, x, out=tmp)
        np.add(tmp, eps2, out=tmp)
        np.sqrt(tmp, out=tmp)
        np.sqrt(tmp, out=tmp)
        np.divide(x, tmp, out=tmp)
        np.multiply(tmp, coef, out=tmp)
        d: np.ndarray = mix @ tmp
        d[0] += q
        d *= inv
        return d

    h = np.stack([x0[:, 0], x0[:, 1]]).astype(float)
    hh[0] = h
    half = 0.5 * h_step
    sixth = h_step / 6.0
    for j in range(j_steps):
        k1 = rhs(h, qs[j])
        k2 = rhs(h + half * k1, qm[j])
        k3 = rhs(h + half * k2, qm[j])
        k4 = rhs(h + h_step * k3, qe[j])
        k2 += k3
        k2 *= 2.0
        k2 += k1
        k2 += k4
        h = h + sixth * k2
        hh[j + 1] = h
    hh = np.ascontiguousarray(hh.transpose(1, 2, 0))  # (2, K, J+1)
    # The derivatives at the nodes in one pass (the true pump flow there: the trajectory is C1); tank 1 as G.
    nodes = slice(0, j_steps * m + 1, m)
    e1, e2 = _rhs(hh[0], hh[1], qp[:, nodes], a1[:, None], a2[:, None], a3[:, None], inv1[:, None], inv2[:, None])
    hh[0] -= vol[:, nodes] * inv1[:, None]
    e1 -= qp[:, nodes] * inv1[:, None]
    return Trajectory(hh, np.stack([e1, e2]), vol, qp, inv1, dt, h_step)


def readings(traj: Trajectory, t: np.ndarray, delay1: np.ndarray, delay2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two sensors' readings at sample times t (N,) for K sets of delays (K,): H(t - d), (K, N) each.

    Times before t = 0 read the initial level (the caller leaves those samples out of the fit)."""
    t1 = np.maximum(t[None, :] - delay1[:, None], 0.0)
    t2 = np.maximum(t[None, :] - delay2[:, None], 0.0)
    return traj.levels_at(t1, 0), traj.levels_at(t2, 1)
