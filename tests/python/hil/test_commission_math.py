"""The estimation maths of hil commission on synthetic data (no bus): two-point calibration, the volume balance
and the lag fit of a pump step, the interface details, the curve written for the emulator and the rig config
tank-controller loads."""

from __future__ import annotations

import configparser
import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hiltools import commission as cm
from hiltools import dbc as _dbc

REPO = Path(__file__).resolve().parents[3]
A1 = A2 = 32.0
a1, a2, a3 = 14.3, 14.3, 20.0


def simulate(q_cmd: float, q0: float, tc: float, h1: float, h2: float, seconds: float, dt: float = 0.01):
    """The rig (docs/plant_model.md) with a first-order drive, integrated finely (RK4 at dt / 10)."""

    def f(x: np.ndarray) -> np.ndarray:
        h1, h2, q = x
        q12 = a3 * np.sign(h1 - h2) * np.sqrt(abs(h1 - h2))
        return np.array(
            [(q - a1 * np.sqrt(max(h1, 0)) - q12) / A1, (q12 - a2 * np.sqrt(max(h2, 0))) / A2, (q_cmd - q) / tc]
        )

    x = np.array([h1, h2, q0])
    h = dt / 10
    rows = []
    for _ in range(round(seconds / dt)):
        for _ in range(10):
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        rows.append(x.copy())
    a = np.array(rows)
    return np.arange(1, len(a) + 1) * dt, a[:, 0], a[:, 1]


def test_two_point_recovers_offset_and_gain() -> None:
    levels = (4.1, 18.3)
    readings = tuple(1.04 * h + 1.2 for h in levels)
    off, gain = cm.two_point((readings[0], readings[1]), levels)
    assert off == pytest.approx(1.2, abs=1e-12)
    assert gain == pytest.approx(1.04, abs=1e-12)
    with pytest.raises(ValueError, match="differ by at least 1 cm"):
        cm.two_point((5.0, 5.2), (5.0, 5.5))
    with pytest.raises(ValueError, match="outside 0.1 .. 10"):
        cm.two_point((5.0, 5.0), (5.0, 15.0))


@pytest.mark.parametrize(
    ("q_cmd", "q0", "h1", "h2", "seconds"),
    [
        (88.0, 0.0, 8.0, 5.0, 8.0),
        (280.0, 3.0, 6.0, 4.0, 3.0),
        (26.4, 100.0, 15.0, 10.0, 4.0),
        (0.0, 60.0, 14.0, 9.0, 4.0),
    ],
)
def test_fit_step_recovers_the_delivered_flow(q_cmd: float, q0: float, h1: float, h2: float, seconds: float) -> None:
    t, H1, H2 = simulate(q_cmd, q0, 1.0, h1, h2, seconds)
    rng = np.random.default_rng(7)
    # The sensors' noise (0.02 cm) and quantisation (0.01 cm), as the emulator's defaults.
    n1 = np.round((H1 + rng.normal(0, 0.02, len(t))) / 0.01) * 0.01
    n2 = np.round((H2 + rng.normal(0, 0.02, len(t))) / 0.01) * 0.01
    tau = t - (t[0] - 0.01)
    fit = cm.fit_step(tau, cm.balance(t, n1, n2, A1, A2, a1, a2))
    assert fit.q_cm3s == pytest.approx(q_cmd, abs=max(0.01 * q_cmd, 1.0))
    assert fit.tc_s == pytest.approx(1.0, rel=0.15) or q_cmd == q0


def test_fit_step_is_not_fooled_by_a_wrong_outlet() -> None:
    """The outlet coefficient enters the flow: a 10 % wrong a1 must show (the fit is no curve-fitting trick)."""
    t, H1, H2 = simulate(88.0, 0.0, 1.0, 10.0, 6.0, 8.0)
    tau = t - (t[0] - 0.01)
    good = cm.fit_step(tau, cm.balance(t, H1, H2, A1, A2, a1, a2)).q_cm3s
    bad = cm.fit_step(tau, cm.balance(t, H1, H2, A1, A2, 1.1 * a1, a2)).q_cm3s
    assert good == pytest.approx(88.0, rel=1e-3)
    assert bad > good + 0.05 * 88.0 * 0.5


def test_monotonic_curve() -> None:
    pts = cm.monotonic_curve([(60, 52.0), (30, 26.0), (90, 51.5), (120, 100.0)])
    assert pts == [(30, 26.0), (60, 52.0), (90, 52.0), (120, 100.0)]
    many = cm.monotonic_curve([(float(c), float(c)) for c in range(10, 130, 10)])
    assert len(many) == 8 and many[0] == (10.0, 10.0) and many[-1] == (120.0, 120.0)


CAN0 = {
    "ifname": "can0",
    "operstate": "UP",
    "linkinfo": {
        "info_kind": "can",
        "info_data": {
            "state": "ERROR-ACTIVE",
            "berr_counter": {"tx": 3, "rx": 0},
            "bittiming": {"bitrate": 500000, "sample_point": "0.875"},
        },
        "info_xstats": {"restarts": 0, "bus_error": 2, "error_warning": 0, "error_passive": 0, "bus_off": 0},
    },
    "stats64": {"rx": {"errors": 1, "dropped": 0}, "tx": {"errors": 0}},
}


def test_parse_ip_details() -> None:
    b = cm.parse_ip_details("can0", json.dumps([CAN0]))
    assert (b.kind, b.virtual, b.state, b.bitrate, b.berr_tx, b.bus_off) == ("can", False, "ERROR-ACTIVE", 500000, 3, 0)
    assert b.healthy() and "500000 bit/s" in b.summary() and "tx 3" in b.summary()
    off = json.loads(json.dumps([CAN0]))
    off[0]["linkinfo"]["info_data"]["state"] = "BUS-OFF"
    assert not cm.parse_ip_details("can0", json.dumps(off)).healthy()
    v = cm.parse_ip_details(
        "vcan0", json.dumps([{"ifname": "vcan0", "operstate": "UNKNOWN", "linkinfo": {"info_kind": "vcan"}}])
    )
    assert v.virtual and "virtual, no bit rate" in v.summary()
    with pytest.raises(ValueError, match="not a CAN interface"):
        cm.parse_ip_details("eth0", json.dumps([{"ifname": "eth0", "linkinfo": {"info_kind": "veth"}}]))
    with pytest.raises(ValueError, match="no JSON"):
        cm.parse_ip_details("can0", "Device not found")


def test_layout_hash_is_the_one_generated_into_the_c(build_dir: Path) -> None:
    header = build_dir / "protocol" / "gen" / "tank_rig_layout.h"
    if not header.exists():
        pytest.fail(f"{header} is missing: build first (scripts/setup)")
    text = header.read_text()
    m = re.search(r"TANK_RIG_LAYOUT_HASH 0x([0-9a-f]{8})u", text)
    assert m is not None, text
    assert cm.dbc_layout_hash() == m.group(1)
    major, minor = _dbc.protocol_version()
    assert f"TANK_RIG_PROTOCOL_MAJOR {major}u" in text and f"TANK_RIG_PROTOCOL_MINOR {minor}u" in text


def test_node_info_verdict() -> None:
    major, minor = _dbc.protocol_version()
    ours = _dbc.layout_hash32()
    assert cm.node_info_verdict((major, minor, ours))[1]
    assert cm.node_info_verdict((major, minor + 1, ours)) == (
        f"protocol {major}.{minor + 1}, layout {ours:08x} (a newer minor: compatible)",
        True,
    )
    text, ok = cm.node_info_verdict((major + 1, minor, ours))
    assert not ok and "built from another DBC" in text
    assert not cm.node_info_verdict((major, minor, ours ^ 1))[1]
    text, ok = cm.node_info_verdict(None)
    assert ok and "no NODE_INFO" in text


def test_sdo_upload_frames() -> None:
    assert cm.sdo_upload_request(32, 0x1018, 2) == (0x620, bytes([0x40, 0x18, 0x10, 2, 0, 0, 0, 0]))
    assert cm.sdo_upload_answer(0x1018, 2, bytes([0x43, 0x18, 0x10, 2, 0x91, 0x01, 0, 0])) == 0x191
    assert cm.sdo_upload_answer(0x1018, 0, bytes([0x4F, 0x18, 0x10, 0, 4, 0xAA, 0xBB, 0xCC])) == 4
    with pytest.raises(cm.CommissionError, match="aborted: code 0x06090011"):
        cm.sdo_upload_answer(0x1018, 5, bytes([0x80, 0x18, 0x10, 5, 0x11, 0x00, 0x09, 0x06]))
    with pytest.raises(cm.CommissionError, match="not for 0x1018 sub 1"):
        cm.sdo_upload_answer(0x1018, 1, bytes([0x43, 0x17, 0x10, 1, 0, 0, 0, 0]))


def test_e2e_matches_the_reference() -> None:
    # docs/protocol.md's check value of CRC-8 SAE J1850 ("123456789" -> 0x4B).
    assert cm.crc8_j1850(b"123456789") == 0x4B


REPORT = {
    "when": "2026-12-17T10:00:00",
    "iface": "vcan0",
    "calibration": {"level1": {"offset_cm": 1.2, "gain": 1.04}, "level2": {"offset_cm": -0.6, "gain": 0.97}},
    "pump": {
        "steps": [
            {"cmd_cm3s": c, "flow_cm3s": 0.88 * c} for c in (30.0, 60.0, 90.0, 120.0, 160.0, 200.0, 250.0, 300.0)
        ],
        "dead_band_cm3s": 25.0,
        "tc_s": 1.02,
    },
}


@pytest.mark.skipif(not os.access(REPO / "build" / "bin" / "tank-controller", os.X_OK), reason="no build")
def test_rig_config_loads_into_tank_controller(tmp_path: Path) -> None:
    ini = tmp_path / "rig.ini"
    ini.write_text(cm.rig_config_text(REPORT))
    r = subprocess.run(
        [str(REPO / "build" / "bin" / "tank-controller"), "--config", str(ini), "--print-config"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0, r.stderr
    cfg = configparser.ConfigParser()
    cfg.read_string(r.stdout)
    assert float(cfg["level1"]["offset"]) == pytest.approx(1.2)
    assert float(cfg["level2"]["gain"]) == pytest.approx(0.97)
    assert float(cfg["pump"]["lag"]) == pytest.approx(1.02)
    # The drive as measured: the controller commands through it (docs/real-rig.md).
    assert float(cfg["pump"]["dead_band"]) == pytest.approx(25.0)
    cmds = [float(x) for x in cfg["pump"]["curve_cmd"].split(",")]
    flows = [float(x) for x in cfg["pump"]["curve_flow"].split(",")]
    # 9 points (0, 0 and the 8 steps) reduced to 8; both ends kept.
    assert len(cmds) == 8 and cmds[0] == 0.0 and cmds[-1] == 300.0
    assert flows == pytest.approx([0.88 * c for c in cmds])


def test_rig_config_leaves_out_a_curve_that_cannot_be_inverted() -> None:
    dead = {**REPORT, "pump": {**REPORT["pump"], "steps": [{"cmd_cm3s": 30.0 * k, "flow_cm3s": 0.0} for k in (1, 2)]}}
    text = cm.rig_config_text(dead)
    assert "curve_cmd" not in text and "no rising flow" in text and "lag = 1.020" in text


@pytest.mark.skipif(not os.access(REPO / "build" / "bin" / "tank-plant", os.X_OK), reason="no build")
def test_plant_config_loads_into_tank_plant(tmp_path: Path) -> None:
    ini = tmp_path / "rig-plant.ini"
    ini.write_text(cm.plant_config_text(REPORT))
    r = subprocess.run(
        [str(REPO / "build" / "bin" / "tank-plant"), "--config", str(ini), "--print-config"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0, r.stderr
    assert "dead_band = 25" in r.stdout and "curve_cmd = 0, " in r.stdout and ", 300\n" in r.stdout


def test_cyclic_heartbeat_period_leaves_out_the_on_change_heartbeats() -> None:
    # A node as plant_nmt.c sends them at a 0.5 s cycle: boot-up at 0, OPERATIONAL at once at 0.1 s (off the
    # cycle's grid), then every 0.5 s. Averaging every interval gave 0.33 s over 1 s.
    beats = [(0.0, "BOOTUP"), (0.01, "PRE_OPERATIONAL"), (0.1, "OPERATIONAL")]
    beats += [(0.5 * k, "OPERATIONAL") for k in range(1, 6)]
    assert cm.cyclic_heartbeat_period(beats) == pytest.approx(0.5)
    # A state change later on and one lost heartbeat do not move it either.
    beats += [(2.7, "STOPPED"), (3.0, "STOPPED"), (3.5, "STOPPED"), (4.5, "STOPPED"), (5.0, "STOPPED")]
    assert cm.cyclic_heartbeat_period(beats) == pytest.approx(0.5)
    # Nothing but on-change heartbeats, or too few: no period.
    assert cm.cyclic_heartbeat_period([(0.0, "BOOTUP"), (0.1, "OPERATIONAL")]) is None
    assert cm.cyclic_heartbeat_period([(0.1, "OPERATIONAL"), (0.6, "OPERATIONAL")]) is None
    assert cm.cyclic_heartbeat_period([]) is None


def test_heartbeat_listen_spans_the_slowest_cycle() -> None:
    assert cm.heartbeat_listen_s([0.5, 0.5, 0.1, 0.0]) == pytest.approx(2.5)
    assert cm.heartbeat_listen_s([0.0]) == pytest.approx(1.0)
    # The window holds at least two intervals between cyclic heartbeats whatever the phase of the cycle.
    for phase in np.linspace(0.0, 0.49, 8):
        beats = [(0.0, "BOOTUP"), (0.1, "OPERATIONAL")]
        t = 0.5 + phase
        while t <= cm.heartbeat_listen_s([0.5]):
            beats.append((t, "OPERATIONAL"))
            t += 0.5
        assert cm.cyclic_heartbeat_period(beats) == pytest.approx(0.5)


def test_vendor_profile_says_there_is_no_handshake() -> None:
    said: list[str] = []
    com = cm.Commissioning(
        cm.Options(iface="can0", lockstep=False, reference="ask", lcm_url=None, profile="vendor", say=said.append)
    )
    com.rig = object()  # type: ignore[assignment]  # the vendor handshake reads nothing from the bus
    com._handshake()
    assert com.report["handshake"] == {"profile": "vendor", "ok": True, "note": "no handshake on a vendor DBC"}
    assert said == ["handshake: no handshake on a vendor DBC (its frames carry no version)"]
    md = cm.report_markdown({"iface": "can0", "when": "now", "handshake": com.report["handshake"]})
    assert "No handshake on a vendor DBC" in md


def test_report_of_a_cia401_identity_and_of_a_foreign_node() -> None:
    ident = {"vendor_id": "0x00000000", "product_code": "0x00000191", "revision": "0x00010000", "serial": "0x54480020"}
    md = cm.report_markdown(
        {"iface": "vcan0", "when": "now", "handshake": {"profile": "cia401", "node_id": 32, "identity": ident}}
    )
    assert "CiA 401 node 32: vendor id 0x00000000, product code 0x00000191" in md
    hs = {
        "profile": "native",
        "dbc_version": "1.0",
        "dbc_layout_hash": cm.dbc_layout_hash(),
        "announced_by_nodes": {"PUMP": "1.0 " + cm.dbc_layout_hash(), "LEVEL2": "2.0 00000000", "SWITCH": None},
        "foreign_nodes": ["LEVEL2 (protocol 2.0, layout 00000000: built from another DBC)"],
        "streams": [],
        "ok": False,
    }
    md = cm.report_markdown({"iface": "vcan0", "when": "now", "handshake": hs})
    assert "NODE_INFO: PUMP 1.0" in md and "SWITCH none" in md
    assert "**built from another DBC: LEVEL2 (protocol 2.0" in md and "MISMATCH" in md
