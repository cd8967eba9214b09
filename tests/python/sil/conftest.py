"""Helpers of the SIL tests: scenario copies, SIL and HIL runs through scripts/hil, and their fingerprints."""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
HIL = REPO / "scripts" / "hil"


def hil_run(scenario: Path | str, out: Path, build_dir: Path, *extra: str, timeout: float = 600) -> None:
    """One ``hil run`` (extra: e.g. --sil, --controller fuzzy); fails the test with hil's output if it fails."""
    cmd = [str(HIL), "run", str(scenario), "--out", str(out), "--build-dir", str(build_dir), "--no-progress", *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr[-4000:]}"
