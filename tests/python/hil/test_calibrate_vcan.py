"""hil calibrate on a real bus recording: a lockstep ``hil run`` of the excitation scenario over vcan0 (tank-plant
and tank-controller as two processes, perturbed plant, sensor noise on), calibrated from the recorder's LCM log and
from the runner's candump log (bus.log, candump -L) alike. Runs inside scripts/vcan-sandbox:
``scripts/vcan-sandbox -- .venv/bin/python -m pytest -q -m vcan tests/python/hil/test_calibrate_vcan.py``."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from hiltools import calibrate as cal
from hiltools import calibrate_data as cdata

from .test_calibrate import HIL, KEYS, RIG, SCENARIO, _recovered

pytestmark = pytest.mark.vcan

DURATION_S = "200"


def test_calibrates_a_lockstep_bus_recording(tmp_path: Path) -> None:
    text = SCENARIO.read_text()
    inline = ", ".join(f'"{KEYS[k]}" = {v!r}' for k, v in RIG.items())
    # A loaded sandbox can stall a lockstep period past the default 0.2 s; waiting longer changes nothing else.
    text = text.replace("seed = 15\n", f"seed = 15\nset = {{ {inline} }}\n", 1)
    text = text.replace('set = { "control.mode"', 'set = { "time.lockstep_timeout" = 10.0, "control.mode"', 1)
    scenario = tmp_path / "rig.toml"
    scenario.write_text(text)
    out = tmp_path / "run"
    cmd = [str(HIL), "run", str(scenario), "--out", str(out), "--duration", DURATION_S, "--no-progress"]
    subprocess.run(cmd, check=True, timeout=1200)
    logs = [out / "run.lcmlog"]
    if shutil.which("candump"):
        assert (out / "bus.log").stat().st_size > 0
        logs.append(out / "bus.log")
    for log in logs:
        rec = cdata.load(log).trimmed()
        f, st, warnings = cal.calibrate([rec], cal.Options(pump_curve="deadband", starts=1, screen=8))
        got = f.values()
        for name, want in RIG.items():
            assert _recovered(name, got[name], want), (log.name, name, got[name], want)
