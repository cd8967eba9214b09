"""hil commission against the emulator over vcan0 (run inside scripts/vcan-sandbox): tank-plant in lockstep with
sensor offsets and gains, a non-linear pump curve and a dead band injected; commissioning must recover each within
2 % and prove that the drive's watchdog stops the pump when tank-controller is killed (docs/real-rig.md)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

from hiltools import dbc as _dbc
from hiltools.runner import private_lcm_url

REPO = Path(__file__).resolve().parents[3]
INJECTED = {
    "level1": {"offset_cm": 1.2, "gain": 1.04},
    "level2": {"offset_cm": -0.6, "gain": 0.97},
}
DEAD_BAND = 25.0
CURVE_CMD = [0.0, 100.0, 200.0, 300.0]
CURVE_FLOW = [0.0, 88.0, 190.0, 280.0]
WATCHDOG_S = 0.5  # pump.watchdog default (docs/config-plant.md)

pytestmark = pytest.mark.vcan


def delivered(cmd: float) -> float:
    """The injected drive: no flow below the dead band, the curve interpolated above (pump.gain 1)."""
    if cmd < DEAD_BAND:
        return 0.0
    for i in range(1, len(CURVE_CMD)):
        if cmd <= CURVE_CMD[i]:
            c0, f0 = CURVE_CMD[i - 1], CURVE_FLOW[i - 1]
            return f0 + (cmd - c0) * (CURVE_FLOW[i] - f0) / (CURVE_CMD[i] - c0)
    return CURVE_FLOW[-1]


@pytest.fixture(scope="module")
def commissioned(tmp_path_factory: pytest.TempPathFactory, build_dir: Path) -> tuple[dict[str, Any], Path]:
    for exe in ("tank-plant", "tank-controller"):
        if not os.access(build_dir / "bin" / exe, os.X_OK):
            pytest.fail(f"{build_dir}/bin/{exe} is missing: build first (scripts/setup)")
    out = tmp_path_factory.mktemp("commission")
    plant_ini = out / "injected.ini"
    plant_ini.write_text(
        "[pump]\n"
        f"dead_band = {DEAD_BAND}\n"
        f"curve_cmd = {', '.join(map(str, CURVE_CMD))}\n"
        f"curve_flow = {', '.join(map(str, CURVE_FLOW))}\n"
        + "".join(f"[{s}]\noffset = {v['offset_cm']}\ngain = {v['gain']}\n" for s, v in INJECTED.items())
    )
    url = private_lcm_url()
    plant_log = (out / "plant.log").open("w")
    plant = subprocess.Popen(
        [str(build_dir / "bin" / "tank-plant"), "run", "--iface", "vcan0", "--time", "lockstep", "--lcm-url", url]
        + ["--duration", "0", "--config", str(plant_ini)],
        stdout=plant_log,
        stderr=subprocess.STDOUT,
    )
    try:
        r = subprocess.run(
            [str(REPO / "scripts" / "hil"), "commission", "--iface", "vcan0", "--time", "lockstep"]
            + ["--reference", "emulator", "--lcm-url", url, "--out", str(out / "result")]
            + ["--controller", str(build_dir / "bin" / "tank-controller")],
            capture_output=True,
            text=True,
            timeout=1500,
        )
    finally:
        plant.terminate()
        plant.wait(timeout=30)
        plant_log.close()
    (out / "commission.out").write_text(r.stdout + r.stderr)
    assert r.returncode == 0, f"hil commission failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads((out / "result" / "commission.json").read_text()), out / "result"


def test_bus_nodes_and_handshake(commissioned: tuple[dict[str, Any], Path]) -> None:
    rep, _ = commissioned
    assert rep["bus"]["virtual"] and "virtual, no bit rate" in rep["bus"]["summary"]
    present = {n["name"]: n for n in rep["nodes"] if n["present"]}
    assert {"PUMP", "LEVEL1", "LEVEL2", "SWITCH"} <= set(present)
    assert all(n["nmt_state"] == "OPERATIONAL" for n in present.values())
    # The cyclic heartbeat (the DBC's GenMsgCycleTime, the plant's nodes.heartbeat), not the boot-up and
    # state-change ones in between: within one period of SYNC.
    for name in ("PUMP", "LEVEL1", "LEVEL2", "SWITCH"):
        assert present[name]["heartbeat_cycle_dbc_s"] == pytest.approx(0.5), name
        assert present[name]["heartbeat_period_s"] == pytest.approx(0.5, abs=0.011), name
    assert rep["handshake"]["ok"] and {s["name"] for s in rep["handshake"]["streams"]} >= {"LEVEL1", "PUMP_FB"}
    # Every emulated node answered commission's NODE_INFO request with this checkout's protocol.
    major, minor = _dbc.protocol_version()
    ours = f"{major}.{minor} {_dbc.layout_hash32():08x}"
    announced = rep["handshake"]["announced_by_nodes"]
    assert {announced[n] for n in ("PUMP", "LEVEL1", "LEVEL2", "SWITCH")} == {ours}, announced
    assert not rep["handshake"]["foreign_nodes"]


def _plant_and_commission(
    build_dir: Path, out: Path, plant_sets: list[str], commission_args: list[str]
) -> subprocess.CompletedProcess[str]:
    """tank-plant in lockstep with plant_sets (--set), then hil commission with commission_args."""
    url = private_lcm_url()
    sets = [a for s in plant_sets for a in ("--set", s)]
    with (out / "plant.log").open("w") as plant_log:
        plant = subprocess.Popen(
            [str(build_dir / "bin" / "tank-plant"), "run", "--iface", "vcan0", "--time", "lockstep", "--lcm-url", url]
            + ["--duration", "0", *sets],
            stdout=plant_log,
            stderr=subprocess.STDOUT,
        )
        try:
            return subprocess.run(
                [str(REPO / "scripts" / "hil"), "commission", "--iface", "vcan0", "--time", "lockstep"]
                + ["--reference", "emulator", "--lcm-url", url, "--out", str(out / "result"), "--skip-watchdog"]
                + commission_args,
                capture_output=True,
                text=True,
                timeout=300,
            )
        finally:
            plant.terminate()
            plant.wait(timeout=30)


def test_handshake_names_a_node_built_from_another_dbc(tmp_path: Path, build_dir: Path) -> None:
    r = _plant_and_commission(build_dir, tmp_path, ["nodes.foreign_info=level2"], [])
    assert r.returncode == 1, r.stdout + r.stderr
    assert "protocol handshake failed: LEVEL2 (protocol" in r.stderr and "built from another DBC" in r.stderr
    rep = json.loads((tmp_path / "result" / "commission.json").read_text())
    assert not rep["handshake"]["ok"] and "calibration" not in rep
    assert [f.split(" ")[0] for f in rep["handshake"]["foreign_nodes"]] == ["LEVEL2"]
    assert "built from another DBC: LEVEL2" in (tmp_path / "result" / "commission.md").read_text()


def test_cia401_identity_by_sdo_upload(tmp_path: Path, build_dir: Path) -> None:
    r = _plant_and_commission(build_dir, tmp_path, ["rig.profile=cia401"], ["--profile", "cia401"])
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads((tmp_path / "result" / "commission.json").read_text())
    # plant_emulator/cia401_node.h: CIA401_NODE_PRODUCT_CODE, _REVISION, _SERIAL_BASE + node id 32.
    assert rep["handshake"]["identity"] == {
        "vendor_id": "0x00000000",
        "product_code": "0x00000191",
        "revision": "0x00010000",
        "serial": "0x54480020",
    }
    assert "not done on this profile" in r.stdout and "calibration" not in rep


def test_sensor_calibration_within_2_percent(commissioned: tuple[dict[str, Any], Path]) -> None:
    rep, _ = commissioned
    for sensor, want in INJECTED.items():
        got = rep["calibration"][sensor]
        assert got["offset_cm"] == pytest.approx(want["offset_cm"], rel=0.02), sensor
        assert got["gain"] == pytest.approx(want["gain"], rel=0.02), sensor


def test_pump_curve_and_dead_band_within_2_percent(commissioned: tuple[dict[str, Any], Path]) -> None:
    rep, _ = commissioned
    for step in rep["pump"]["steps"]:
        assert step["flow_cm3s"] == pytest.approx(delivered(step["cmd_cm3s"]), rel=0.02), step
    assert rep["pump"]["dead_band_cm3s"] == pytest.approx(DEAD_BAND, rel=0.02)


def test_drive_watchdog_stops_the_pump(commissioned: tuple[dict[str, Any], Path]) -> None:
    rep, _ = commissioned
    wd = rep["watchdog"]
    assert wd["ok"] and wd["flow_before_cm3s"] > 50.0
    assert WATCHDOG_S - 0.011 <= wd["watchdog_reported_after_s"] <= WATCHDOG_S + 0.021
    # After the trip the flow follows the drive's lag (model.tc = 1 s) down: 5 % within the trip + 3.5 Tc.
    assert wd["flow_below_5pct_after_s"] <= WATCHDOG_S + 3.5


def test_rig_config_is_what_the_controller_loads(commissioned: tuple[dict[str, Any], Path], build_dir: Path) -> None:
    _, out = commissioned
    r = subprocess.run(
        [str(build_dir / "bin" / "tank-controller"), "--config", str(out / "rig.ini"), "--print-config"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0, r.stderr
    assert (out / "commission.md").read_text().count("## ") >= 5
