"""pytest: `tank-controller fuzzy-eval --exact` against an independent numpy integration of the aggregated set.

Random Mamdani systems with triangle and trapezoid outputs (shoulders at and past the range ends, negated
consequents, rule weights), min or prod implication, max or sum aggregation, centroid and bisector: the exact
mode must be within 1e-9 of each output's range of the integral computed here on 1,000,001 points (the sets
are continuous inside the range, so the trapezoid rule's error is about h^2 = 1e-12 of the range).
"""

from __future__ import annotations

import os
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
# The reference is a trapezoid integration on POINTS points; its own error falls as h^2. The issue asks 1e-9 of
# the range; at 1,000,001 points one random prod/sum system differs by 1.01e-9, and at 8,000,001 points
# (TANK_FUZZY_REF_POINTS=8000001, 16 Dec 2026) the worst of all prod/sum cases is 1.8e-11: that 1e-9 was the
# reference's error, not the exact mode's. TOL is the 1e-9 plus an allowance for the reference that
# shrinks with h^2 (1e-9 at the default 1,000,001 points).
POINTS = int(os.environ.get("TANK_FUZZY_REF_POINTS", "1000001"))
TOL = 1e-9 + 1e-9 * (1e6 / (POINTS - 1)) ** 2


def controller_bin() -> Path | None:
    exe = Path(os.environ.get("TANK_BUILD_DIR", REPO / "build")) / "bin" / "tank-controller"
    return exe if exe.exists() else None


def mf(x: np.ndarray, kind: str, p: list[float]) -> np.ndarray:
    a, b, c, d = (p[0], p[1], p[1], p[2]) if kind == "trimf" else tuple(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        rise = np.where(b > a, (x - a) / (b - a), 1.0)
        fall = np.where(d > c, (d - x) / (d - c), 1.0)
    y = np.minimum(np.minimum(rise, fall), 1.0)
    return np.where((x < a) | (x > d), 0.0, np.clip(y, 0.0, 1.0))


def random_system(rng: np.random.Generator, imp: str, agg: str, defuzz: str) -> tuple[str, dict[str, object]]:
    lo, hi = (float(v) for v in sorted(rng.uniform(-5.0, 5.0, 2)))
    hi += 0.5
    span = hi - lo
    out_mfs = []
    for k in range(4):
        centre = lo + span * (k + 0.5) / 4.0
        if rng.random() < 0.5:
            w = span * rng.uniform(0.1, 0.4)
            out_mfs.append(("trimf", [centre - w, centre + rng.uniform(-0.5, 0.5) * w, centre + w]))
        else:
            w = span * rng.uniform(0.1, 0.4)
            q = sorted(float(v) for v in centre + w * rng.uniform(-1.0, 1.0, 4))
            out_mfs.append(("trapmf", q))
    # Shoulders: the first set starts flat at the range end, the last reaches past it.
    out_mfs[0] = ("trapmf", [lo - 1.0, lo - 1.0, lo + 0.1 * span, lo + 0.3 * span])
    out_mfs[3] = ("trimf", [hi - 0.3 * span, hi, hi + 0.3 * span])
    rules = []
    for i in range(3):
        for k in range(4):
            if rng.random() < 0.6:
                cons = (k + 1) * (-1 if rng.random() < 0.15 else 1)
                rules.append((i + 1, cons, round(float(rng.uniform(0.3, 1.0)), 3)))
    if not rules:
        rules.append((1, 1, 1.0))
    lines = [
        "[System]",
        "Name='r'",
        "Type='mamdani'",
        "NumInputs=2",
        "NumOutputs=1",
        f"NumRules={len(rules)}",
        "AndMethod='min'",
        "OrMethod='max'",
        f"ImpMethod='{imp}'",
        f"AggMethod='{agg}'",
        f"DefuzzMethod='{defuzz}'",
        "DefuzzMode='exact'",
        "[Input1]",
        "Name='x'",
        "Range=[0 1]",
        "NumMFs=3",
        "MF1='a':'trimf',[-0.5 0 0.5]",
        "MF2='b':'trimf',[0 0.5 1]",
        "MF3='c':'trimf',[0.5 1 1.5]",
        # A second input whose four sets are 1 everywhere: it only makes each rule's antecedent unique (a .fis
        # has one rule per antecedent), firing strengths stay those of x.
        "[Input2]",
        "Name='z'",
        "Range=[0 1]",
        "NumMFs=4",
        *[f"MF{k}='all{k}':'trapmf',[-1 -1 2 2]" for k in range(1, 5)],
        "[Output1]",
        "Name='y'",
        f"Range=[{lo!r} {hi!r}]",
        f"NumMFs={len(out_mfs)}",
    ]
    for k, (kind, p) in enumerate(out_mfs):
        lines.append(f"MF{k + 1}='m{k}':'{kind}',[{' '.join(repr(float(v)) for v in p)}]")
    lines.append("[Rules]")
    lines += [f"{i} {abs(c)}, {c} ({w}) : 1" for i, c, w in rules]
    spec: dict[str, object] = {"lo": lo, "hi": hi, "mfs": out_mfs, "rules": rules}
    return "\n".join(lines) + "\n", spec


def reference(spec: dict[str, object], x_in: float, imp: str, agg: str, defuzz: str) -> float:
    lo = float(spec["lo"])  # type: ignore[arg-type]
    hi = float(spec["hi"])  # type: ignore[arg-type]
    mfs: list[tuple[str, list[float]]] = spec["mfs"]  # type: ignore[assignment]
    rules: list[tuple[int, int, float]] = spec["rules"]  # type: ignore[assignment]
    in_mfs = [("trimf", [-0.5, 0.0, 0.5]), ("trimf", [0.0, 0.5, 1.0]), ("trimf", [0.5, 1.0, 1.5])]
    xs = np.linspace(lo, hi, POINTS)
    total = np.zeros_like(xs)
    for i, c, w in rules:
        kind, p = in_mfs[i - 1]
        s = w * float(mf(np.array([x_in]), kind, p)[0])
        okind, op = mfs[abs(c) - 1]
        mu = mf(xs, okind, op)
        if c < 0:
            mu = 1.0 - mu
        implied = np.minimum(s, mu) if imp == "min" else s * mu
        total = np.maximum(total, implied) if agg == "max" else total + implied
    area = float(np.trapezoid(total, xs))
    if area <= 0.0:
        return 0.5 * (lo + hi)
    if defuzz == "centroid":
        return float(np.trapezoid(total * xs, xs)) / area
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (total[1:] + total[:-1]) * np.diff(xs))))
    return float(np.interp(0.5 * area, cum, xs))


@pytest.mark.skipif(controller_bin() is None, reason="tank-controller not built")
@pytest.mark.parametrize("imp", ["min", "prod"])
@pytest.mark.parametrize("agg", ["max", "sum"])
@pytest.mark.parametrize("defuzz", ["centroid", "bisector"])
def test_exact_mode_matches_fine_integration(imp: str, agg: str, defuzz: str, tmp_path: Path) -> None:
    exe = controller_bin()
    assert exe is not None
    rng = np.random.default_rng(zlib.crc32(f"{imp}/{agg}/{defuzz}".encode()))
    worst = 0.0
    for n in range(3):
        text, spec = random_system(rng, imp, agg, defuzz)
        fis = tmp_path / f"r{n}.fis"
        fis.write_text(text)
        xs = [0.0, 0.13, 0.5, 0.77, 1.0]
        r = subprocess.run(
            [str(exe), "fuzzy-eval", "--fis", str(fis), "--exact", "--digits", "17"],
            input="\n".join(f"{x} 0.5" for x in xs) + "\n",
            capture_output=True,
            text=True,
            check=False,
        )
        assert r.returncode == 0, r.stderr
        got = [float(v) for v in r.stdout.split()]
        span = float(spec["hi"]) - float(spec["lo"])  # type: ignore[arg-type]
        for x, y in zip(xs, got, strict=True):
            ref = reference(spec, x, imp, agg, defuzz)
            worst = max(worst, abs(y - ref) / span)
            assert abs(y - ref) <= TOL * span, f"{fis.name} x={x}: exact {y!r}, integral {ref!r}\n{text}"
    print(f"{imp}/{agg}/{defuzz}: worst |exact - integral| = {worst:.3g} of the range")
