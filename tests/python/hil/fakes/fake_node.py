"""Stand-ins for tank-plant and tank-controller that speak only LCM, for testing the runner without a CAN bus.

Invoked as `fake_node.py plant|controller ARGS...` with the options of docs/contracts.md section 4. The fake
controller runs a first-order level model in lockstep-like fast time (one period per millisecond of wall time),
takes setpoints from its events file and from TANK_CONTROLLER_CMD (rejecting > 20 cm, as the real one's
setpoint.max), and goes SAFE with the pump off when the fake plant's truth stops for 0.1 s controller time.
Environment: FAKE_PLANT_EXIT_AFTER=S makes the plant exit with status 3 after S s of wall time;
FAKE_CONTROLLER_HANG_AT=T makes the controller stop publishing (but keep running) at controller time T.
Events: the plant's run.die ends it with status 137 at its time; the controller's hmi.setpoint is handled like an
LCM SET_SETPOINT.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time

import lcm

from hiltools import lcmtypes

types = lcmtypes.load_types()
stop = False


def on_term(signum: int, frame: object) -> None:
    global stop
    stop = True


def options(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    for opt in (
        "--iface",
        "--lcm-url",
        "--time",
        "--period",
        "--scale",
        "--duration",
        "--model",
        "--h1",
        "--h2",
        "--seed",
        "--events",
        "--algorithm",
        "--setpoint",
    ):
        ap.add_argument(opt)
    ap.add_argument("--set", action="append", default=[])
    return ap.parse_args(argv)


def events(path: str | None) -> list[tuple[float, str, str]]:
    out = []
    if path:
        for line in open(path):
            line = line.split("#")[0].strip()
            if line:
                t, key, value = line.split()
                out.append((float(t), key, value))
    return out


def plant(a: argparse.Namespace) -> int:
    lc = lcm.LCM(a.lcm_url)
    crash_at = time.monotonic() + float(os.environ.get("FAKE_PLANT_EXIT_AFTER", "inf"))
    print("fake plant: started", flush=True)
    t = 0.0
    period = float(a.period)
    die_at = next((te for te, key, _ in events(a.events) if key == "run.die"), math.inf)
    # Lockstep: plant time is the controller's; the fake follows the controller's status for it.
    ctrl_t = [0.0]

    def on_status(channel: str, data: bytes) -> None:
        ctrl_t[0] = types.controller_status_t.decode(data).utime / 1e6

    lc.subscribe(lcmtypes.CH_STATUS, on_status)
    while not stop:
        while lc.handle_timeout(0) > 0:
            pass
        if ctrl_t[0] >= die_at - 1e-9:
            print(f"fake plant: run.die at t = {ctrl_t[0]:.6f} s", flush=True)
            os._exit(137)
        tr = types.plant_truth_t()
        tr.utime = int(round(t * 1e6))
        tr.h2_cm = 9.0
        lc.publish(lcmtypes.CH_TRUTH, tr.encode())
        if time.monotonic() >= crash_at:
            print("fake plant: boom (simulated crash)", flush=True)
            return 3
        time.sleep(0.001)
        t += period
    print("fake plant: SIGTERM, bye", flush=True)
    return 0


def controller(a: argparse.Namespace) -> int:
    lc = lcm.LCM(a.lcm_url)
    state = {"sp": float(a.setpoint), "last_truth": time.monotonic()}

    def hmi_setpoint(setpoint_cm: float) -> None:
        if setpoint_cm <= 20.0:
            state["sp"] = setpoint_cm
        else:
            print(f"fake controller: setpoint {setpoint_cm} rejected", flush=True)

    def on_cmd(channel: str, data: bytes) -> None:
        msg = types.controller_command_t.decode(data)
        if msg.command == msg.SET_SETPOINT:
            hmi_setpoint(msg.setpoint_cm)

    def on_truth(channel: str, data: bytes) -> None:
        state["last_truth"] = time.monotonic()

    lc.subscribe(lcmtypes.CH_CMD, on_cmd)
    lc.subscribe(lcmtypes.CH_TRUTH, on_truth)
    hang_at = float(os.environ.get("FAKE_CONTROLLER_HANG_AT", "inf"))
    ev = events(a.events)
    period = float(a.period)
    n = int(round(float(a.duration) / period))
    h2 = 9.0
    safe = False
    for k in range(n + 1):
        if stop:
            print("fake controller: SIGTERM, bye", flush=True)
            return 0
        t = k * period
        while ev and ev[0][0] <= t + 1e-9:
            _, key, value = ev.pop(0)
            if key == "setpoint.h2":
                state["sp"] = float(value)
            elif key == "hmi.setpoint":
                hmi_setpoint(float(value))
        while lc.handle_timeout(0) > 0:
            pass
        if time.monotonic() - state["last_truth"] > 0.1:
            safe = True
        h2 += (state["sp"] - h2) * period / 2.0
        if t >= hang_at:
            while not stop:
                time.sleep(0.01)
            return 0
        st = types.controller_status_t()
        st.utime = int(round(t * 1e6))
        st.cycle = k
        st.setpoint_cm = state["sp"]
        st.h1_cm = 1.5 * h2
        st.h2_cm = h2
        st.q_cmd_cm3s = 0.0 if safe else 95.0 + 50.0 * (state["sp"] - h2)
        st.state = 3 if safe else 2
        st.algorithm = 1 if a.algorithm == "fuzzy" else 0
        st.kp, st.ki, st.kd = 83.5, 14.5, 120.0
        lc.publish(lcmtypes.CH_STATUS, st.encode())
        time.sleep(0.001)
    print("fake controller: duration reached", flush=True)
    return 0


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, on_term)
    role = sys.argv[1]
    args = options(sys.argv[2:])
    sys.exit(plant(args) if role == "plant" else controller(args))
