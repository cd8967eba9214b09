"""The demo's 8 lockstep runs give the golden telemetry of tests/golden/demo_telemetry.json, byte for byte
(compute_time_us masked: it is measured on the wall clock). Guards refactors: a change that is meant to alter
the runs records the manifest again (tests/golden/golden.py record) and says so in its commit."""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.vcan

REPO = Path(__file__).resolve().parents[3]
_spec = importlib.util.spec_from_file_location("golden", REPO / "tests" / "golden" / "golden.py")
assert _spec is not None and _spec.loader is not None
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)


def test_demo_runs_match_the_golden_telemetry(tmp_path: Path, build_dir: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    r = subprocess.run([str(REPO / "scripts" / "hil"), "compare", *golden.SCENARIOS, "--out", str(out),
                        "--build-dir", str(build_dir)], capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, f"hil compare failed:\n{r.stderr[-4000:]}"
    rc = golden.check(out, golden.DEFAULT_MANIFEST)
    assert rc == 0, capsys.readouterr().out
