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


# A lockstep period waits time.lockstep_timeout (0.2 s) of wall clock for the plant before it advances without
# data; a busy machine can stall the plant that long, which changes the run for reasons that are not the code's.
# The copies the test runs wait 10 s instead: without a stall the runs are the demo's to the byte.
PATIENT_LOCKSTEP = '\n[controller]\nset = { "time.lockstep_timeout" = 10.0 }\n'


def patient_scenarios(folder: Path) -> list[str]:
    paths = []
    for name in golden.SCENARIOS:
        text = (REPO / "scenarios" / f"{name}.toml").read_text()
        assert "\n[controller]\n" in text and "time.lockstep_timeout" not in text, name
        (folder / f"{name}.toml").write_text(text.replace("\n[controller]\n", PATIENT_LOCKSTEP, 1))
        paths.append(str(folder / f"{name}.toml"))
    return paths


def test_demo_runs_match_the_golden_telemetry(
    tmp_path: Path, build_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    r = subprocess.run(
        [
            str(REPO / "scripts" / "hil"),
            "compare",
            *patient_scenarios(tmp_path),
            "--out",
            str(out),
            "--build-dir",
            str(build_dir),
        ],
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert r.returncode == 0, f"hil compare failed:\n{r.stderr[-4000:]}"
    rc = golden.check(out, golden.DEFAULT_MANIFEST)
    assert rc == 0, capsys.readouterr().out
