"""`tank-plant simulate` against scipy's solve_ivp on the same ODE and input, and its CSV error handling.

Run by CTest (label unit) with the venv's python; TANK_PLANT_BIN points at the executable.
The reference ODE is written here from the equations in plant_emulator/model/tank_model.h (paper eq. (6)/(7)
with the corrected sign of the interconnecting flow, eq. (25) for the drive, eq. (26)+(19) for the linear
model), independently of the C code.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

BIN = Path(os.environ.get("TANK_PLANT_BIN", "build/bin/tank-plant"))
A1 = A2 = 32.0
TC = 1.0
QMAX = 300.0
H_EPS = 1e-3


def rsqrt(x: float, h: float = H_EPS) -> float:
    """sign(x)*sqrt(|x|), replaced by a cubic below |x| < h (the model's regularisation, same formula)."""
    ax = abs(x)
    if ax >= h:
        return math.copysign(math.sqrt(ax), x)
    return x * (3.0 * h - ax) / (2.0 * h * math.sqrt(h))


def nonlinear_rhs(qc: float, a: tuple[float, float, float], qd: tuple[float, float]):
    def f(_t: float, y: np.ndarray) -> list[float]:
        h1, h2, qp = y
        q12 = a[2] * rsqrt(h1 - h2)
        return [
            (qp - a[0] * rsqrt(h1) - q12 + qd[0]) / A1,
            (q12 - a[1] * rsqrt(h2) + qd[1]) / A2,
            (min(max(qc, 0.0), QMAX) - qp) / TC,
        ]

    return f


def linear_rhs(qc: float):
    """h2(s)/q(s) = 0.045/(46.159 s^2 + 13.645 s + 0.65295), tau1 dh1/dt = -h1 + k1 q + k12 h2, q = Qp - qop."""
    num, den2, den1, den0 = 0.045, 46.159, 13.645, 0.65295
    tau1, k1, k12, qop = 7.445, 0.23267, 0.6453, 95.64

    def f(_t: float, y: np.ndarray) -> list[float]:
        h1, h2, dh2, qp = y
        q = qp - qop
        return [
            (-h1 + k1 * q + k12 * h2) / tau1,
            dh2,
            (num * q - den1 * dh2 - den0 * h2) / den2,
            (min(max(qc, 0.0), QMAX) - qp) / TC,
        ]

    return f


def reference_pieces(
    pieces: list[tuple[float, float, object]], y0: list[float], period: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Integrates piece by piece ((t_start, t_stop, rhs) in order); states at k*period up to the last t_stop."""
    n = int(math.floor(pieces[-1][1] / period + 1e-9))
    t_out = np.arange(n + 1) * period
    y = np.array(y0, dtype=float)
    out = [y.copy()]
    k = 1
    for t_start, t_stop, f in pieces:
        if t_stop <= t_start:
            continue
        inside: list[float] = []
        while k <= n and t_out[k] <= t_stop + 1e-12:
            inside.append(min(float(t_out[k]), t_stop))
            k += 1
        t_eval = inside if inside and abs(inside[-1] - t_stop) <= 1e-12 else inside + [t_stop]
        sol = solve_ivp(f, (t_start, t_stop), y, method="Radau", rtol=1e-11, atol=1e-12, t_eval=t_eval)
        assert sol.success, sol.message
        out.extend(sol.y[:, j].copy() for j in range(len(inside)))
        y = sol.y[:, -1].copy()
    return t_out, np.array(out)


def reference(
    rows: list[tuple[float, float]], y0: list[float], rhs, period: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Each command holds from its row's time to the next row's."""
    pieces = [(rows[i][0], rows[i + 1][0], rhs(rows[i][1])) for i in range(len(rows) - 1)]
    return reference_pieces(pieces, y0, period)


def run_simulate(tmp_path: Path, text: str, *args: str) -> subprocess.CompletedProcess[str]:
    cmds = tmp_path / "cmds.csv"
    cmds.write_text(text)
    return subprocess.run(
        [str(BIN), "simulate", "--input", str(cmds), "--output", str(tmp_path / "states.csv"), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def read_states(tmp_path: Path) -> dict[str, np.ndarray]:
    with open(tmp_path / "states.csv", newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        data = np.array([[float(v) for v in row] for row in reader])
    assert header[:4] == ["t", "h1", "h2", "q_pump"]
    return {name: data[:, i] for i, name in enumerate(header)}


def rows_of(text: str) -> list[tuple[float, float]]:
    lines = text.strip().splitlines()[1:]
    return [(float(a), float(b)) for a, b in (line.split(",") for line in lines)]


STEPS = "t,q_cmd\n0,95.64\n2.005,150\n5,40\n6.5,40\n8.333,0\n10,0\n"


@pytest.mark.parametrize(
    "h1,h2,qp,text",
    [
        (13.6, 9.0, 95.64, STEPS),  # around the operating point, commands between samples
        (0.0, 10.0, 0.0, "t,q_cmd\n0,50\n3,120\n6,0\n"),  # reverse flow tank 2 -> tank 1, tank 1 from empty
    ],
)
def test_nonlinear_matches_solve_ivp(tmp_path: Path, h1: float, h2: float, qp: float, text: str) -> None:
    r = run_simulate(tmp_path, text, "--h1", str(h1), "--h2", str(h2), "--set", f"model.qp_init={qp}")
    assert r.returncode == 0, r.stderr
    s = read_states(tmp_path)
    t_ref, y_ref = reference(rows_of(text), [h1, h2, qp], lambda q: nonlinear_rhs(q, (14.3, 14.3, 20.0), (0.0, 0.0)))
    assert len(s["t"]) == len(t_ref)
    np.testing.assert_allclose(s["t"], t_ref, atol=1e-9)
    assert np.max(np.abs(s["h1"] - y_ref[:, 0])) < 1e-5
    assert np.max(np.abs(s["h2"] - y_ref[:, 1])) < 1e-5
    assert np.max(np.abs(s["q_pump"] - y_ref[:, 2])) < 1e-5
    # Q12 = a3*sqrt(H1 - H2) is steep where the heads cross (slope a3/(2 sqrt(dH))): compare it away from there.
    dh = y_ref[:, 0] - y_ref[:, 1]
    q12 = np.array([20.0 * rsqrt(d) for d in dh])
    away = np.abs(dh) > 0.1
    assert np.max(np.abs(s["q12"][away] - q12[away])) < 1e-4


def test_disturbance_and_coefficients(tmp_path: Path) -> None:
    text = "t,q_cmd\n0,95.64\n4,95.64\n"
    r = run_simulate(
        tmp_path,
        text,
        "--h1",
        "13.6",
        "--h2",
        "9",
        "--set",
        "model.qp_init=95.64",
        "--set",
        "disturbance.qd2=-20",
        "--set",
        "model.a2=18",
    )
    assert r.returncode == 0, r.stderr
    s = read_states(tmp_path)
    t_ref, y_ref = reference(
        rows_of(text), [13.6, 9.0, 95.64], lambda q: nonlinear_rhs(q, (14.3, 18.0, 20.0), (0.0, -20.0))
    )
    assert np.max(np.abs(s["h2"] - y_ref[:, 1])) < 1e-5
    assert np.all(s["qd2"] == -20.0)


def test_events_take_effect_at_their_instant(tmp_path: Path) -> None:
    """--events with simulate: a load disturbance at 1 s and a new outlet coefficient at 2.005 s (applied at
    the first sample instant at or after it, 2.01 s, as in `tank-plant run`)."""
    events = tmp_path / "ev.txt"
    events.write_text("1 disturbance.qd2 -20\n2.005 model.a2 18\n3 level1.fault stuck\n")
    text = "t,q_cmd\n0,95.64\n4,95.64\n"
    r = run_simulate(
        tmp_path, text, "--h1", "13.6", "--h2", "9", "--set", "model.qp_init=95.64", "--events", str(events)
    )
    assert r.returncode == 0, r.stderr
    s = read_states(tmp_path)
    a = (14.3, 14.3, 20.0)
    b = (14.3, 18.0, 20.0)
    _, y_ref = reference_pieces(
        [
            (0.0, 1.0, nonlinear_rhs(95.64, a, (0.0, 0.0))),
            (1.0, 2.01, nonlinear_rhs(95.64, a, (0.0, -20.0))),
            (2.01, 4.0, nonlinear_rhs(95.64, b, (0.0, -20.0))),
        ],
        [13.6, 9.0, 95.64],
    )
    assert np.max(np.abs(s["h1"] - y_ref[:, 0])) < 1e-5
    assert np.max(np.abs(s["h2"] - y_ref[:, 1])) < 1e-5
    assert s["qd2"][99] == 0.0 and s["qd2"][100] == -20.0


def test_linear_matches_solve_ivp(tmp_path: Path) -> None:
    text = "t,q_cmd\n0,95.64\n1,120\n150,120\n"
    r = run_simulate(
        tmp_path, text, "--h1", "13.6", "--h2", "9", "--set", "model.qp_init=95.64", "--set", "model.type=linear"
    )
    assert r.returncode == 0, r.stderr
    s = read_states(tmp_path)
    t_ref, y_ref = reference(rows_of(text), [0.0, 0.0, 0.0, 95.64], linear_rhs)
    assert np.max(np.abs(s["h1"] - (13.6 + y_ref[:, 0]))) < 1e-5
    assert np.max(np.abs(s["h2"] - (9.0 + y_ref[:, 1]))) < 1e-5
    # The unit step of eq. (26) settles at K = 0.045/0.65295 cm per cm^3/s.
    assert s["h2"][-1] - 9.0 == pytest.approx(24.36 * 0.045 / 0.65295, rel=0.02)


@pytest.mark.parametrize(
    "text,line_msg",
    [
        ("time,flow\n0,1\n", "cmds.csv:1: bad header; expected the first line to be 't,q_cmd'"),
        ("t,q_cmd\n0,1\n1,abc\n", "cmds.csv:3: not a number; expected two comma-separated numbers 't,q_cmd'"),
        ("t,q_cmd\n0,1\n2,1\n1,1\n", "cmds.csv:4: t = 1 s is before the previous row's 2 s; t must not decrease"),
        ("t,q_cmd\n0,-5\n", "cmds.csv:2: q_cmd = -5 cm^3/s: expected a finite flow >= 0 cm^3/s"),
        ("t,q_cmd\n0,1\n1,nan\n", "cmds.csv:3: q_cmd = nan cm^3/s: expected a finite flow >= 0 cm^3/s"),
        ("t,q_cmd\n", "cmds.csv:1: no command rows after the header"),
    ],
)
def test_malformed_csv(tmp_path: Path, text: str, line_msg: str) -> None:
    r = run_simulate(tmp_path, text)
    assert r.returncode == 2
    assert line_msg in r.stderr
    assert r.stderr.startswith("tank-plant simulate: ")


def test_missing_arguments_and_bad_config(tmp_path: Path) -> None:
    r = subprocess.run([str(BIN), "simulate", "--input", "x.csv"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "--input CMDS.csv and --output STATES.csv are required" in r.stderr
    r = run_simulate(tmp_path, STEPS, "--h1", "31")
    assert r.returncode == 2
    assert "[model] h1_init = '31': above the rim; allowed: 0 .. 30 cm (model.rim1)" in r.stderr


def test_reported_q12_is_the_integrated_flow(tmp_path: Path) -> None:
    """STATES.csv q12 is a3*r(H1 - H2) of the reported levels at every row, also where the heads cross
    (where an independent trajectory differs by its level error times the steep slope)."""
    text = "t,q_cmd\n0,50\n3,120\n6,0\n"
    r = run_simulate(tmp_path, text, "--h1", "0", "--h2", "10")
    assert r.returncode == 0, r.stderr
    s = read_states(tmp_path)
    dh = s["h1"] - s["h2"]
    assert np.min(np.abs(dh)) < 0.05  # the heads do cross in this run
    q12 = np.array([20.0 * rsqrt(d) for d in dh])
    assert np.max(np.abs(s["q12"] - q12)) < 1e-9


def test_stats_line(tmp_path: Path) -> None:
    """--stats prints the CVODE counters of the run on stderr, one 'cvode key=value' line."""
    r = run_simulate(tmp_path, "t,q_cmd\n0,300\n1,0\n2,0\n", "--h1", "29.5", "--set", "model.qp_init=300", "--stats")
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stderr.splitlines() if ln.startswith("cvode "))
    stats = {k: int(v) for k, v in (kv.split("=", 1) for kv in line.split()[1:])}
    assert stats["advances"] == 200  # one per 10 ms sample period
    # No bound against the sample count: between command changes the samples are interpolated
    # (tank_model_advance_within), so a step may cover several samples or a sample several steps.
    assert stats["steps"] > 0
    assert stats["rhs_evals"] > stats["steps"]
    assert stats["overflow_events"] == 1 and stats["mode_leave_events"] == 1
    assert stats["reinits"] >= 3  # the command steps and the two mode switches
    bad = subprocess.run([str(BIN), "--stats"], capture_output=True, text=True, timeout=10)
    assert bad.returncode == 2 and "belong to 'tank-plant simulate'" in bad.stderr


@pytest.mark.parametrize("signo", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_cleanly(tmp_path: Path, signo: int) -> None:
    """SIGINT/SIGTERM during a long run: exit 0, STATES.csv complete up to the sample where it stopped."""
    cmds = tmp_path / "cmds.csv"
    cmds.write_text("t,q_cmd\n0,120\n36000,120\n")  # 10 h of plant time: several seconds of work
    out = tmp_path / "states.csv"
    proc = subprocess.Popen(
        [str(BIN), "simulate", "--input", str(cmds), "--output", str(out)], stderr=subprocess.PIPE, text=True
    )
    # Signal only once it is integrating (handlers installed, rows being written), even on a loaded machine.
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not (out.exists() and out.stat().st_size > 100_000):
        assert proc.poll() is None
        time.sleep(0.02)
    proc.send_signal(signo)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "stopped by a signal at t = " in err
    text = out.read_text()
    assert text.endswith("\n")
    lines = text.splitlines()
    assert lines[0].startswith("t,h1,h2,q_pump") and 1 < len(lines) < 3_600_002
    t = [float(line.split(",")[0]) for line in lines[1:]]
    assert t == pytest.approx([0.01 * k for k in range(len(t))], abs=1e-9)
    assert all(len(line.split(",")) == 14 for line in lines[1:])
