"""hil vendor-map: the layouts it writes decode what cantools encodes, and bad mappings are refused by name."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import cantools
import pytest

from hiltools import vendor

REPO = Path(__file__).resolve().parents[3]
DBC = REPO / "protocol" / "vendor" / "example_rig.dbc"
MAP = REPO / "protocol" / "vendor" / "example_map.toml"


def _db() -> Any:
    return cantools.database.load_file(str(DBC))


def _map() -> dict[str, Any]:
    return tomllib.loads(MAP.read_text())


def _decode(layout: vendor.SignalLayout, data: bytes) -> float:
    """An independent reading of the layout text's bits (DBC numbering), to compare with cantools."""
    bits = []
    pos = layout.start
    for _ in range(layout.length):
        bits.append((data[pos // 8] >> (pos % 8)) & 1)
        if layout.big_endian:
            pos = pos + 15 if pos % 8 == 0 else pos - 1
        else:
            pos += 1
    if layout.big_endian:
        bits.reverse()  # collected from the MSB down
    raw = sum(b << k for k, b in enumerate(bits))
    if layout.signed and raw >> (layout.length - 1):
        raw -= 1 << layout.length
    return raw * layout.factor + layout.offset


@pytest.mark.parametrize("level_mm", [-5.5, 0.0, 123.4, 599.9])
def test_levels_decode_as_cantools_says_in_cm(level_mm: float) -> None:
    db = _db()
    layouts = {s.key: s for s in vendor.build(db, _map())}
    data = db.get_message_by_name("LT1_PV").encode({"Status": 0, "LevelMM": level_mm})
    assert _decode(layouts["h1"], data) == pytest.approx(level_mm / 10.0, abs=1e-9)
    assert layouts["h1"].big_endian and layouts["h1"].signed
    assert layouts["h1"].cycle_ms == 10


def test_flow_and_enable_share_the_command_frame() -> None:
    db = _db()
    layouts = {s.key: s for s in vendor.build(db, _map())}
    data = db.get_message_by_name("DRIVE_SETPOINT").encode({"RunCmd": 1, "SpeedRef": 95.64})
    assert _decode(layouts["flow_cmd"], data) == pytest.approx(95.64, abs=0.005)
    assert _decode(layouts["enable"], data) == 1
    fb = db.get_message_by_name("DRIVE_STATUS").encode({"Running": 1, "Tripped": 1, "FlowMeas": 250.125})
    assert _decode(layouts["flow_fb"], fb) == pytest.approx(250.125)
    assert _decode(layouts["pump_fault"], fb) == 1
    assert layouts["pump_fault"].ok == 0


def test_cli_writes_the_profile_and_section(tmp_path: Path) -> None:
    out = tmp_path / "vendor.ini"
    r = subprocess.run(
        [sys.executable, "-m", "hiltools", "vendor-map", str(DBC), "--map", str(MAP), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert "[rig]\nprofile = vendor\n" in text
    assert "h2 = id=0x632 dlc=4 start=15 length=16 order=big signed=1 factor=0.01 offset=-1 " in text
    assert "h2_status_ok = 0" in text


def test_the_shipped_rig_config_is_what_vendor_map_writes(tmp_path: Path, build_dir: Path) -> None:
    """protocol/vendor/example_rig.ini (scenarios/paper_step_vendor.toml's rig_config) is vendor-map's output for
    the example DBC and map, byte for byte, and both processes load it."""
    out = tmp_path / "example_rig.ini"
    r = subprocess.run(
        [sys.executable, "-m", "hiltools", "vendor-map", str(DBC), "--map", str(MAP), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    shipped = REPO / "protocol" / "vendor" / "example_rig.ini"
    assert out.read_bytes() == shipped.read_bytes(), "regenerate it: scripts/hil vendor-map ... --out " + str(shipped)
    for exe in ("tank-controller", "tank-plant"):
        p = subprocess.run(
            [str(build_dir / "bin" / exe), "run", "--config", str(shipped), "--print-config"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert p.returncode == 0, f"{exe}: {p.stderr}"
        assert "profile = vendor" in p.stdout
        assert "flow_cmd = id=0x200 dlc=8 start=23 length=16 order=big" in p.stdout


def _refused(mapping: dict[str, Any], *words: str) -> None:
    with pytest.raises(vendor.VendorMapError) as exc:
        vendor.build(_db(), mapping)
    for w in words:
        assert w in str(exc.value)


def test_bad_mappings_are_refused_by_name() -> None:
    m = _map()
    del m["h2"]
    _refused(m, "[h2] missing")
    m = _map()
    m["h1"]["signal"] = "LT1_PV.Nope"
    _refused(m, "LT1_PV has no signal Nope", "LevelMM")
    m = _map()
    m["h1"]["signal"] = "NOPE.LevelMM"
    _refused(m, "no message NOPE", "LT1_PV")
    m = _map()
    m["enable"]["signal"] = "DRIVE_STATUS.Running"
    _refused(m, "same message")
    m = _map()
    m["h3"] = {"signal": "LT1_PV.LevelMM"}
    _refused(m, "unknown rig signal", "h3")
    m = _map()
    m["h1_status"] = {"signal": "LT1_PV.Status"}
    _refused(m, "needs ok")
    m = _map()
    m["enable"]["scale"] = 2.0
    _refused(m, "scale applies to levels and flows only")


def test_a_message_without_cycle_time_needs_one_in_the_map(tmp_path: Path) -> None:
    text = DBC.read_text().replace('BA_ "GenMsgCycleTime" BO_ 528 10;\n', "")
    dbc = tmp_path / "nocycle.dbc"
    dbc.write_text(text)
    db = cantools.database.load_file(str(dbc))
    with pytest.raises(vendor.VendorMapError, match="DRIVE_STATUS has no GenMsgCycleTime"):
        vendor.build(db, _map())
    m = _map()
    m["cycle_ms"] = {"DRIVE_STATUS": 20}
    layouts = {s.key: s for s in vendor.build(db, m)}
    assert layouts["flow_fb"].cycle_ms == 20
