"""`hil live` terminal dashboard fed with synthetic controller telemetry over LCM."""

from __future__ import annotations

import os
import random
import subprocess
import threading
import time
from pathlib import Path

import lcm

from hiltools import lcmtypes, live

REPO = Path(__file__).resolve().parents[3]


def publisher(url: str, seconds: float) -> None:
    types = lcmtypes.load_types()
    lc = lcm.LCM(url)
    t_end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < t_end:
        st = types.controller_status_t()
        st.utime = k * 10000
        st.cycle = k
        st.setpoint_cm = 10.0
        st.h2_cm = 9.5 + 0.001 * k
        st.h1_cm = 14.0
        st.q_cmd_cm3s = 120.0
        st.state = 2
        st.algorithm = 1
        lc.publish(lcmtypes.CH_STATUS, st.encode())
        k += 1
        time.sleep(0.01)


def test_tui_shows_levels_state_and_flow() -> None:
    url = f"udpm://239.255.76.67:{random.randint(20000, 60000)}?ttl=0"
    th = threading.Thread(target=publisher, args=(url, 3.0), daemon=True)
    th.start()
    env = dict(os.environ, DISPLAY="")
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "live", "--lcm-url", url, "--seconds", "2"],
        capture_output=True,
        text=True,
        env=env,
        timeout=30,
    )
    th.join()
    assert r.returncode == 0, r.stderr
    assert "state RUN" in r.stdout and "algorithm fuzzy" in r.stdout
    assert "setpoint H2   10.000 cm" in r.stdout
    assert "pump Qp cmd   120.00 cm^3/s" in r.stdout
    assert "H2, last 60 s: [" in r.stdout


def test_tui_without_telemetry_says_so() -> None:
    url = f"udpm://239.255.76.67:{random.randint(20000, 60000)}?ttl=0"
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "live", "--tui", "--lcm-url", url, "--seconds", "1"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 1
    assert f"waiting for {lcmtypes.CH_STATUS}" in r.stdout
    assert f"no {lcmtypes.CH_STATUS} message on {url}" in r.stderr


def test_sparkline() -> None:
    assert live.sparkline([0.0, 1.0, 2.0]) == " ▄█"
    assert live.sparkline([]) == ""
    assert len(live.sparkline([float(i) for i in range(500)], width=50)) == 50


def test_window_mode_builds_its_figure_headless() -> None:
    # With DISPLAY set hil live opens a matplotlib window; under the Agg backend show() returns at once, which
    # runs the whole set-up (figure, animation) without a display.
    url = f"udpm://239.255.76.67:{random.randint(20000, 60000)}?ttl=0"
    env = dict(os.environ, DISPLAY=":99", MPLBACKEND="Agg")
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "live", "--lcm-url", url, "--seconds", "1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert r.returncode in (0, 1), r.stderr
    assert "Traceback" not in r.stderr
