#!/usr/bin/env python3
"""Benchmark of the algorithm libraries next to their peers, in one run on the same input vectors.

1. bench_algorithms steps: ns per PID step and per fuzzy PID step (in-process, C).
2. The same .fis evaluated on an E x CE grid by
   - our engine (bench_algorithms eval, C),
   - fuzzylite 6 (Debian CLI: .fis imported, `fuzzylite benchmark` for the timing, FLD export for values),
   - scikit-fuzzy 0.5 (its membership functions, interp_membership and centroid defuzz, min/max Mamdani),
   printing ns/eval, the ratio to ours and the largest output difference to ours per output.
3. The same comparison at high defuzzification resolution, to separate quadrature differences (each
   engine samples the output universe its own way) from disagreements in the inference itself.

Prints figures only; it is not a test.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Variable:
    name: str
    lo: float
    hi: float
    mfs: dict[int, tuple[str, str, list[float]]] = field(default_factory=dict)


@dataclass
class Fis:
    inputs: list[Variable]
    outputs: list[Variable]
    rules: list[tuple[list[int], list[int], float, int]]


def parse_fis(path: Path) -> Fis:
    """Reads the .fis subset the shipped files use (enough for the peers; the C parser is the real one)."""
    inputs: list[Variable] = []
    outputs: list[Variable] = []
    rules: list[tuple[list[int], list[int], float, int]] = []
    section = ""
    current: Variable | None = None
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line[0] in "%#":
            continue
        if line.startswith("["):
            section = line.strip("[]")
            if section.startswith("Input") or section.startswith("Output"):
                current = Variable("", 0.0, 1.0)
                (inputs if section.startswith("Input") else outputs).append(current)
            continue
        if section == "Rules":
            m = re.match(r"([-\d\s]+),([-\d\s]+)\(([\d.]+)\)\s*:\s*(\d)", line)
            if m is None:
                raise ValueError(f"{path}: cannot read rule '{line}'")
            rules.append(
                (
                    [int(v) for v in m.group(1).split()],
                    [int(v) for v in m.group(2).split()],
                    float(m.group(3)),
                    int(m.group(4)),
                )
            )
            continue
        if current is None or "=" not in line:
            continue
        key, value = (s.strip() for s in line.split("=", 1))
        if key == "Name":
            current.name = value.strip("'")
        elif key == "Range":
            current.lo, current.hi = (float(v) for v in value.strip("[]").split())
        elif key.startswith("MF"):
            m = re.match(r"'([^']+)'\s*:\s*'([^']+)'\s*,\s*\[([^\]]*)\]", value)
            if m is None:
                raise ValueError(f"{path}: cannot read MF '{line}'")
            current.mfs[int(key[2:])] = (
                m.group(1),
                m.group(2),
                [float(v) for v in m.group(3).replace(",", " ").split()],
            )
    return Fis(inputs, outputs, rules)


def grid(fis: Fis, n: int) -> np.ndarray:
    """n x n vectors spanning both input universes (inside them: engines differ in clamping outside)."""
    a = np.linspace(fis.inputs[0].lo, fis.inputs[0].hi, n)
    b = np.linspace(fis.inputs[1].lo, fis.inputs[1].hi, n)
    return np.array([(x, y) for x in a for y in b])


def write_vectors(path: Path, x: np.ndarray, header: list[str] | None = None) -> None:
    with path.open("w") as f:
        if header:
            f.write(" ".join(header) + "\n")
        for row in x:
            f.write(" ".join(f"{v:.17g}" for v in row) + "\n")


def key_values(text: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2:
            try:
                out[parts[0]] = float(parts[1])
            except ValueError:
                pass
    return out


def run(cmd: list[str]) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}")
    return proc.stdout


def ours(
    bench: Path, fis_path: Path, tmp: Path, x: np.ndarray, resolution: int, repeat: int
) -> tuple[float, np.ndarray]:
    inp = tmp / "ours_in.txt"
    out = tmp / "ours_out.txt"
    write_vectors(inp, x)
    kv = key_values(
        run(
            [
                str(bench),
                "eval",
                "--fis",
                str(fis_path),
                "--inputs",
                str(inp),
                "--repeat",
                str(repeat),
                "--resolution",
                str(resolution),
                "--outputs",
                str(out),
            ]
        )
    )
    return kv["fuzzy_eval_ns"], np.loadtxt(out, ndmin=2)


def fuzzylite(
    exe: str, fis_path: Path, tmp: Path, x: np.ndarray, resolution: int, runs: int, names: list[str]
) -> tuple[float, np.ndarray]:
    fll = tmp / "engine.fll"
    run([exe, "-i", str(fis_path), "-if", "fis", "-o", str(fll), "-of", "fll", "-decimals", "12"])
    text = re.sub(r"defuzzifier: Centroid \d+", f"defuzzifier: Centroid {resolution}", fll.read_text())
    fll.write_text(text)
    fld_in = tmp / "fl_in.fld"
    write_vectors(fld_in, x, names)
    fld_out = tmp / "fl_out.fld"
    run([exe, "-i", str(fll), "-if", "fll", "-o", str(fld_out), "-of", "fld", "-d", str(fld_in), "-decimals", "12"])
    y = np.loadtxt(fld_out, skiprows=1, ndmin=2)[:, len(names) :]
    bench_out = run([exe, "benchmark", str(fll), str(fld_in), str(runs)])
    lines = [ln for ln in bench_out.splitlines() if "\t" in ln]
    # Without expected outputs in the FLD, the error columns of the header are missing from the values row:
    # locate the fields around the units instead ("... runs evaluations nanoseconds sum(t) mean(t) ...").
    values = lines[-1].split("\t")
    if "nanoseconds" not in values:
        raise RuntimeError(f"fuzzylite benchmark: no timing in '{lines[-1]}'")
    i = values.index("nanoseconds")
    evaluations = float(values[i - 1])
    if evaluations != len(x):
        raise RuntimeError(f"fuzzylite benchmark evaluated {evaluations} vectors, expected {len(x)}")
    ns = float(values[i + 2]) / evaluations
    return ns, y


def skfuzzy(fis: Fis, x: np.ndarray, points: int) -> tuple[float, np.ndarray]:
    """Mamdani min/max/centroid with scikit-fuzzy's numpy API (membership functions, interp_membership,
    defuzz). Its control API would need networkx, which the project does not install."""
    import skfuzzy as fuzz

    def mf(universe: np.ndarray, kind: str, p: list[float]) -> np.ndarray:
        if kind == "trimf":
            return fuzz.trimf(universe, p)
        if kind == "trapmf":
            return fuzz.trapmf(universe, p)
        if kind == "gaussmf":
            return fuzz.gaussmf(universe, p[1], p[0])
        raise ValueError(f"MF type {kind} not handled by this script")

    in_u = [np.linspace(v.lo, v.hi, points) for v in fis.inputs]
    in_mf = [{k: mf(u, kind, p) for k, (_, kind, p) in v.mfs.items()} for v, u in zip(fis.inputs, in_u, strict=True)]
    out_u = [np.linspace(v.lo, v.hi, points) for v in fis.outputs]
    out_mf = [{k: mf(u, kind, p) for k, (_, kind, p) in v.mfs.items()} for v, u in zip(fis.outputs, out_u, strict=True)]
    for ant_idx, con_idx, _weight, conn in fis.rules:
        if conn != 1 or min(ant_idx) <= 0 or min(con_idx) <= 0:
            raise ValueError("this script maps only AND rules with positive indices to skfuzzy")
    y = np.zeros((len(x), len(fis.outputs)))
    t0 = time.perf_counter_ns()
    for i, row in enumerate(x):
        degrees = [
            {k: fuzz.interp_membership(u, m, float(v)) for k, m in mfs.items()}
            for u, mfs, v in zip(in_u, in_mf, row, strict=True)
        ]
        agg = [np.zeros_like(u) for u in out_u]
        for ant_idx, con_idx, weight, _ in fis.rules:
            strength = weight * min(d[k] for d, k in zip(degrees, ant_idx, strict=True))
            for o, k in enumerate(con_idx):
                agg[o] = np.fmax(agg[o], np.fmin(strength, out_mf[o][k]))
        y[i] = [fuzz.defuzz(u, a, "centroid") for u, a in zip(out_u, agg, strict=True)]
    ns = (time.perf_counter_ns() - t0) / len(x)
    return ns, y


def diff_line(label: str, y: np.ndarray, ref: np.ndarray, fis: Fis) -> str:
    parts = []
    for o, v in enumerate(fis.outputs):
        d = float(np.max(np.abs(y[:, o] - ref[:, o])))
        parts.append(f"{v.name} {d:.3g} ({100.0 * d / (v.hi - v.lo):.3g} % of range)")
    return f"  {label:<28} max |diff| vs ours: " + ", ".join(parts)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench-bin", type=Path, required=True, help="path of the bench_algorithms executable")
    ap.add_argument("--fis", type=Path, required=True, help=".fis file to evaluate (2 inputs)")
    ap.add_argument("--grid", type=int, default=41, help="grid points per input for the timing/comparison run")
    ap.add_argument("--repeat", type=int, default=50, help="repetitions of the grid for our engine's timing")
    ap.add_argument("--fuzzylite-runs", type=int, default=10, help="runs of the grid in fuzzylite's benchmark mode")
    ap.add_argument("--fuzzylite", default="fuzzylite", help="fuzzylite CLI executable")
    ap.add_argument("--hires-grid", type=int, default=11, help="grid points per input for the high-resolution check")
    ap.add_argument("--hires", type=int, default=100001, help="defuzzification points for the high-resolution check")
    ap.add_argument(
        "--skfuzzy-hires",
        type=int,
        default=10001,
        help="universe points for skfuzzy in the high-resolution check (it is slow)",
    )
    ap.add_argument("--no-skfuzzy", action="store_true", help="leave scikit-fuzzy out")
    args = ap.parse_args()

    fis = parse_fis(args.fis)
    if len(fis.inputs) != 2:
        print("this script builds 2-D grids: the .fis needs 2 inputs", file=sys.stderr)
        return 2
    names = [v.name for v in fis.inputs]
    fl_exe = shutil.which(args.fuzzylite)
    with tempfile.TemporaryDirectory(prefix="bench_alg_") as d:
        tmp = Path(d)
        steps = key_values(run([str(args.bench_bin), "steps", "--fis", str(args.fis)]))
        print("== controller step (in-process, C, -O2)")
        print(f"  PID (Table II gains)        {steps['pid_step_ns']:9.1f} ns/step")
        print(
            f"  fuzzy PID (25 rules, 3 out) {steps['fuzzy_pid_step_ns']:9.1f} ns/step "
            f"({steps['fuzzy_pid_over_pid']:.0f} x PID; budget at 10 ms: "
            f"{100.0 * steps['fuzzy_pid_step_ns'] / 1e7:.3f} %)"
        )

        x = grid(fis, args.grid)
        print(f"\n== {args.fis.name} on a {args.grid}x{args.grid} grid ({len(x)} vectors), default resolutions")
        ns_ours, y_ours = ours(args.bench_bin, args.fis, tmp, x, 101, args.repeat)
        rows = [("tank fuzzy (C), 101 points", ns_ours, None)]
        if fl_exe is None:
            print("  fuzzylite CLI not found: skipped")
        else:
            ns_fl, y_fl = fuzzylite(fl_exe, args.fis, tmp, x, 100, args.fuzzylite_runs, names)
            rows.append(("fuzzylite 6, Centroid 100", ns_fl, y_fl))
        if not args.no_skfuzzy:
            ns_sk, y_sk = skfuzzy(fis, x, 101)
            rows.append(("scikit-fuzzy, 101 points", ns_sk, y_sk))
        for label, ns, _ in rows:
            print(f"  {label:<28} {ns:12.1f} ns/eval   {ns / ns_ours:8.2f} x ours")
        for label, _, y in rows[1:]:
            print(diff_line(label, y, y_ours, fis))

        xh = grid(fis, args.hires_grid)
        print(f"\n== high resolution on a {args.hires_grid}x{args.hires_grid} grid: quadrature differences vanish")
        _, yh_ours = ours(args.bench_bin, args.fis, tmp, xh, args.hires, 1)
        ns_lo, yl_ours = ours(args.bench_bin, args.fis, tmp, xh, 101, 1)
        print(diff_line(f"ours 101 vs ours {args.hires}", yl_ours, yh_ours, fis))
        if fl_exe is not None:
            _, yh_fl = fuzzylite(fl_exe, args.fis, tmp, xh, args.hires - 1, 1, names)
            print(diff_line(f"fuzzylite Centroid {args.hires - 1}", yh_fl, yh_ours, fis))
        if not args.no_skfuzzy:
            _, yh_sk = skfuzzy(fis, xh, args.skfuzzy_hires)
            print(diff_line(f"scikit-fuzzy {args.skfuzzy_hires} points", yh_sk, yh_ours, fis))
    return 0


if __name__ == "__main__":
    sys.exit(main())
