"""The demo's 8 lockstep runs give the golden telemetry of tests/golden/demo_telemetry.json, byte for byte
(compute_time_us masked: it is measured on the wall clock). Guards refactors: a change that is meant to alter
the runs records the manifest again (tests/golden/golden.py record) and says so in its commit. The runs are the
session's `demo_runs` (tests/python/conftest.py), which the end-to-end bands read too."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest

pytestmark = pytest.mark.vcan


def test_demo_runs_match_the_golden_telemetry(
    golden: ModuleType, demo_runs: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = golden.check(demo_runs, golden.DEFAULT_MANIFEST)
    assert rc == 0, capsys.readouterr().out
