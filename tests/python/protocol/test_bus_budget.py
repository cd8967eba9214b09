"""The bus budget of tank_rig.dbc holds: worst case (bit stuffing included) <= 10 % of 500 kbit/s at 10 ms."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import cantools


def _budget(repo_dir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(repo_dir / "build" / "bin" / "tank-bus"), "budget", *args], capture_output=True, text=True, check=False
    )


def test_worst_case_load_within_ten_percent_at_500k(repo_dir: Path) -> None:
    r = _budget(repo_dir, "--bitrate", "500000", "--period", "0.01", "--check")
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"\(([\d.]+) %\): within the 10 % limit", r.stdout)
    assert m is not None, r.stdout
    assert float(m.group(1)) <= 10.0


def test_check_fails_above_the_limit(repo_dir: Path) -> None:
    r = _budget(repo_dir, "--bitrate", "250000", "--period", "0.01", "--check")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "ABOVE" in r.stdout


def test_budget_agrees_with_an_independent_count_from_the_dbc(repo_dir: Path) -> None:
    """The same sum from cantools' reading of the DBC: 47 + 8n + floor((34 + 8n - 1) / 4) bits per frame."""
    db = cantools.database.load_file(str(repo_dir / "protocol" / "tank_rig.dbc"))
    sync_cycle = db.get_message_by_name("SYNC").cycle_time
    bps = 0.0
    for msg in db.messages:
        if not msg.cycle_time:
            continue
        n = msg.length
        bits = 47 + 8 * n + (34 + 8 * n - 1) // 4
        bps += bits * 1000.0 / msg.cycle_time
    assert sync_cycle == 10
    r = _budget(repo_dir)
    m = re.search(r"(\d+) bit/s worst case", r.stdout)
    assert m is not None, r.stdout
    assert int(m.group(1)) == round(bps)


def test_bad_arguments_are_refused(repo_dir: Path) -> None:
    for args in (["--bitrate", "0"], ["--period", "-1"], ["--limit", "150"], ["extra"]):
        r = _budget(repo_dir, *args)
        assert r.returncode == 2, args
        assert "allowed" in r.stderr or "unexpected" in r.stderr
