"""``hil live``: levels, setpoint, pump flow and state as they arrive over LCM.

A matplotlib window where there is a display (DISPLAY set and not --tui), otherwise a terminal dashboard redrawn
in place with ANSI escapes (plain line output when stdout is not a terminal, e.g. in a test or a pipe).
"""

from __future__ import annotations

import collections
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

import lcm

from . import dbc, lcmtypes
from .lcmtypes import CH_STATUS, CH_TRUTH

SPARK = " ▁▂▃▄▅▆▇█"
HISTORY_S = 60.0


@dataclass
class LiveState:
    """The latest messages and a short history of H2 and the setpoint."""

    status: Any = None
    truth: Any = None
    received: int = 0
    # (t s, h2 cm, setpoint cm, q_cmd cm^3/s, h1 cm)
    history: collections.deque[tuple[float, float, float, float, float]] = field(
        default_factory=lambda: collections.deque(maxlen=6000)
    )

    def on_status(self, msg: Any) -> None:
        self.status = msg
        self.received += 1
        self.history.append((msg.utime / 1e6, msg.h2_cm, msg.setpoint_cm, msg.q_cmd_cm3s, msg.h1_cm))

    def on_truth(self, msg: Any) -> None:
        self.truth = msg


def sparkline(values: list[float], width: int = 50) -> str:
    vals = [v for v in values if math.isfinite(v)]
    if not vals:
        return ""
    step = max(1, len(values) // width)
    picked = [values[i] for i in range(0, len(values), step)][-width:]
    lo, hi = min(vals), max(vals)
    span = hi - lo if hi > lo else 1.0
    return "".join(" " if not math.isfinite(v) else SPARK[int((v - lo) / span * (len(SPARK) - 1))] for v in picked)


def dashboard_lines(state: LiveState, url: str) -> list[str]:
    s = state.status
    if s is None:
        return [f"hil live: waiting for {CH_STATUS} on {url} ..."]
    lines = [
        f"tank-hil live  {url}   controller time {s.utime / 1e6:9.2f} s   cycle {s.cycle}",
        f"state {dbc.state_names().get(s.state, s.state):<15} "
        f"algorithm {dbc.algorithm_names().get(s.algorithm, s.algorithm):<6}"
        f" pump {'enabled' if s.pump_enable else 'disabled'}   faults 0x{s.fault_bits:x}"
        f"  SAFE cause 0x{s.safe_cause:x}",
        f"setpoint H2 {s.setpoint_cm:8.3f} cm   H2 {s.h2_cm:8.3f} cm   H1 {s.h1_cm:8.3f} cm"
        f"   error {s.error_cm:+8.3f} cm",
        f"pump Qp cmd {s.q_cmd_cm3s:8.2f} cm^3/s   feedback {s.q_pump_fb_cm3s:8.2f} cm^3/s",
        f"gains Kp {s.kp:8.3f}  Ki {s.ki:8.3f}  Kd {s.kd:8.3f}"
        f"   terms P {s.p_term:8.2f}  I {s.i_term:8.2f}  D {s.d_term:8.2f}",
    ]
    if state.truth is not None:
        tr = state.truth
        lines.append(
            f"plant truth H1 {tr.h1_cm:8.3f} cm  H2 {tr.h2_cm:8.3f} cm  Qp {tr.q_pump_cm3s:8.2f}  "
            f"Qd1 {tr.qd1_cm3s:+7.2f}  Qd2 {tr.qd2_cm3s:+7.2f}  spilled {tr.spilled1_cm3 + tr.spilled2_cm3:.1f} cm^3"
        )
    t_now = s.utime / 1e6
    recent = [h for h in state.history if h[0] >= t_now - HISTORY_S]
    lines.append(f"H2, last {HISTORY_S:g} s: [{sparkline([h[1] for h in recent])}]")
    lines.append(f"Qp, last {HISTORY_S:g} s: [{sparkline([h[3] for h in recent])}]")
    return lines


def _subscribe(lc: lcm.LCM, state: LiveState, types: Any) -> None:
    def on_status(channel: str, data: bytes) -> None:
        try:
            state.on_status(types.controller_status_t.decode(data))
        except ValueError:
            pass

    def on_truth(channel: str, data: bytes) -> None:
        try:
            state.on_truth(types.plant_truth_t.decode(data))
        except ValueError:
            pass

    lc.subscribe(CH_STATUS, on_status)
    lc.subscribe(CH_TRUTH, on_truth)


def run_tui(url: str, seconds: float | None, out: TextIO = sys.stdout, refresh_s: float = 0.5) -> int:
    types = lcmtypes.load_types()
    lc = lcm.LCM(url)
    state = LiveState()
    _subscribe(lc, state, types)
    tty = out.isatty()
    t_end = time.monotonic() + seconds if seconds is not None else math.inf
    next_draw = 0.0
    drawn = 0
    try:
        while time.monotonic() < t_end:
            lc.handle_timeout(50)
            now = time.monotonic()
            if now >= next_draw:
                lines = dashboard_lines(state, url)
                if tty:
                    out.write("\x1b[H\x1b[J" + "\n".join(lines) + "\n")
                else:
                    out.write("\n".join(lines) + "\n\n")
                out.flush()
                drawn += 1
                next_draw = now + refresh_s
    except KeyboardInterrupt:
        pass
    if state.received == 0:
        print(
            f"hil live: no {CH_STATUS} message on {url} (is tank-controller running with --lcm-url {url}?)",
            file=sys.stderr,
        )
        return 1
    return 0


def run_window(url: str, seconds: float | None) -> int:
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    types = lcmtypes.load_types()
    lc = lcm.LCM(url)
    state = LiveState()
    _subscribe(lc, state, types)
    fig, (ax_l, ax_q) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    (l_sp,) = ax_l.plot([], [], "k--", label="setpoint")
    (l_h2,) = ax_l.plot([], [], "tab:blue", label="H2")
    (l_h1,) = ax_l.plot([], [], "tab:green", label="H1")
    (l_q,) = ax_q.plot([], [], "tab:purple", label="Qp commanded")
    ax_l.set_ylabel("level, cm")
    ax_q.set_ylabel("flow, cm^3/s")
    ax_q.set_xlabel("controller time, s")
    for a in (ax_l, ax_q):
        a.grid(True, alpha=0.3)
        a.legend(loc="upper left", fontsize=8)
    t_end = time.monotonic() + seconds if seconds is not None else math.inf

    def update(_frame: int) -> Any:
        while lc.handle_timeout(0) > 0:
            pass
        if time.monotonic() >= t_end:
            plt.close(fig)
            return ()
        h = list(state.history)
        if h:
            t = [x[0] for x in h]
            l_h2.set_data(t, [x[1] for x in h])
            l_sp.set_data(t, [x[2] for x in h])
            l_q.set_data(t, [x[3] for x in h])
            l_h1.set_data(t, [x[4] for x in h])
            for a in (ax_l, ax_q):
                a.relim()
                a.autoscale_view()
            s = state.status
            ax_l.set_title(
                f"{dbc.state_names().get(s.state, s.state)}, "
                f"{dbc.algorithm_names().get(s.algorithm, s.algorithm)}, "
                f"t = {s.utime / 1e6:.1f} s"
            )
        return (l_sp, l_h2, l_h1, l_q)

    anim = FuncAnimation(fig, update, interval=200, cache_frame_data=False)
    plt.show()
    del anim
    return 0 if state.received else 1


def run(url: str | None, tui: bool, seconds: float | None) -> int:
    url = url or lcm_default_url()
    if not tui and os.environ.get("DISPLAY"):
        return run_window(url, seconds)
    return run_tui(url, seconds)


def lcm_default_url() -> str:
    return os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")
