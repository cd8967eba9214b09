"""pytest for run_bench.py: the .fis reader the peers are built from, the grid, and (when the C bench is
built) agreement of our engine with the scikit-fuzzy path at high resolution."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(HERE))

import run_bench  # noqa: E402

FIS = REPO / "controller" / "fis" / "fuzzy_pid.fis"


def bench_bin() -> Path | None:
    build = Path(os.environ.get("TANK_BUILD_DIR", REPO / "build"))
    exe = build / "bin" / "bench_algorithms"
    return exe if exe.exists() else None


def test_parse_shipped_fis() -> None:
    fis = run_bench.parse_fis(FIS)
    assert [v.name for v in fis.inputs] == ["E", "CE"]
    assert [v.name for v in fis.outputs] == ["Kp", "Ki", "Kd"]
    assert len(fis.rules) == 25
    assert fis.outputs[1].lo > 0.0  # Ki is never scheduled to zero
    assert fis.inputs[0].mfs[3] == ("Z", "trimf", [-0.25, 0.0, 0.25])


def test_grid_spans_universes() -> None:
    fis = run_bench.parse_fis(FIS)
    x = run_bench.grid(fis, 5)
    assert x.shape == (25, 2)
    assert x[:, 0].min() == fis.inputs[0].lo and x[:, 1].max() == fis.inputs[1].hi


def test_key_values_ignores_other_lines() -> None:
    assert run_bench.key_values("a 1.5\nnoise here now\nb 2\n") == {"a": 1.5, "b": 2.0}


def test_skfuzzy_path_matches_rule_table_at_rest() -> None:
    # E = CE = 0 fires only (Z, Z): Kp = M and Kd = M (the range midpoints), Ki = B cut at the range end,
    # whose centroid is a quarter range (the triangle's half width) / 3 below the end.
    fis = run_bench.parse_fis(FIS)
    _, y = run_bench.skfuzzy(fis, np.array([[0.0, 0.0]]), 1001)
    kp, ki, kd = fis.outputs
    assert y[0, 0] == pytest.approx((kp.lo + kp.hi) / 2, abs=1e-9)
    assert y[0, 2] == pytest.approx((kd.lo + kd.hi) / 2, abs=1e-9)
    assert y[0, 1] == pytest.approx(ki.hi - (ki.hi - ki.lo) / 12, abs=0.01)


@pytest.mark.skipif(bench_bin() is None, reason="bench_algorithms not built (set TANK_BUILD_DIR)")
def test_our_engine_agrees_with_skfuzzy(tmp_path: Path) -> None:
    fis = run_bench.parse_fis(FIS)
    x = run_bench.grid(fis, 7)
    exe = bench_bin()
    assert exe is not None
    _, ours = run_bench.ours(exe, FIS, tmp_path, x, 20001, 1)
    _, sk = run_bench.skfuzzy(fis, x, 20001)
    for o, v in enumerate(fis.outputs):
        assert np.max(np.abs(ours[:, o] - sk[:, o])) < 1e-4 * (v.hi - v.lo)
