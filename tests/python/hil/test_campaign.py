"""The campaign's evaluation, table and docs writer with synthetic telemetry (no bus): tests/python/hil/
test_campaign_vcan.py runs the real rows."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest

from hiltools import campaign, lcmtypes
from hiltools.scenario import load

REPO = Path(__file__).resolve().parents[3]

NAMES = lcmtypes.fault_names()
TRIPS = lcmtypes.trip_mask()
BIT = {name: bit for bit, name in NAMES.items()}

ROW = """
name = "{name}"
duration_s = 10.0
[plant]
seed = 1
[[timeline]]
t = 5.0
level2_fault = "fail_low"
[expect]
fault = "LEVEL2 fail low"
where = "LEVEL2 sensor"
class = "sensor"
reaction = "{reaction}"
bits = ["LEVEL2_TIMEOUT"]
detect_within_s = 2.0
pump_off_within_s = 2.0
max_h1_cm = 28.5
max_spilled_cm3 = 0.0
"""


def scenario(tmp_path: Path, reaction: str = "SAFE", name: str = "row") -> object:
    p = tmp_path / f"{name}.toml"
    text = ROW.format(name=name, reaction=reaction)
    if reaction == "none":  # a no-fault row has no detection or pump-off bound
        text = text.replace("detect_within_s = 2.0\npump_off_within_s = 2.0\n", "")
    p.write_text(text)
    return load(str(p))


def columns(safe_at: float | None, bit: int, h1_peak: float = 20.0, spill: float = 0.0) -> dict[str, list[float]]:
    """10 s at 10 ms: RUN, from safe_at SAFE with `bit` as cause and the pump off."""
    cols: dict[str, list[float]] = {
        k: []
        for k in (
            "t",
            "state",
            "fault_bits",
            "safe_cause",
            "q_cmd",
            "pump_enable",
            "h1",
            "h2",
            "true_h1",
            "true_h2",
            "spilled1",
            "spilled2",
        )
    }
    for k in range(1001):
        t = k * 0.01
        safe = safe_at is not None and t >= safe_at - 1e-9
        cols["t"].append(t)
        cols["state"].append(3.0 if safe else 2.0)
        cols["fault_bits"].append(float(bit) if safe else 0.0)
        cols["safe_cause"].append(float(bit) if safe else 0.0)
        cols["q_cmd"].append(0.0 if safe else 95.0)
        cols["pump_enable"].append(0.0 if safe else 1.0)
        cols["h1"].append(13.6)
        cols["h2"].append(9.0)
        cols["true_h1"].append(h1_peak if k == 700 else 13.6)
        cols["true_h2"].append(9.0)
        cols["spilled1"].append(spill if k > 800 else 0.0)
        cols["spilled2"].append(0.0)
    return cols


def test_a_row_that_meets_its_bounds(tmp_path: Path) -> None:
    s = scenario(tmp_path)
    cols = columns(6.0, BIT["LEVEL2_TIMEOUT"])
    cols["fault_bits"][550] = float(BIT["LOCKSTEP_TIMEOUT"])  # a warning first: the trip is the detection
    row = campaign.evaluate(s, cols, NAMES, TRIPS)  # type: ignore[arg-type]
    assert row.injected_s == 5.0
    assert row.detected_s == pytest.approx(1.0)
    assert row.check == "LEVEL2_TIMEOUT"
    assert row.reaction == "SAFE"
    assert row.pump_off_s == pytest.approx(1.0)
    assert (row.max_h1_cm, row.max_h2_cm, row.spilled_cm3) == (20.0, 9.0, 0.0)
    assert row.meets, row.failures


def test_each_bound_can_fail(tmp_path: Path) -> None:
    s = scenario(tmp_path)
    late = campaign.evaluate(s, columns(7.5, BIT["HB_LEVEL2"], h1_peak=29.2, spill=3.0), NAMES, TRIPS)  # type: ignore[arg-type]
    assert late.failures == [
        "detected by HB_LEVEL2, expected one of LEVEL2_TIMEOUT",
        "detected after 2.50 s, bound 2 s",
        "pump off after 2.50 s, bound 2 s",
        "max H1 29.200, bound 28.5",
        "spilled 3.000, bound 0",
    ]
    never = campaign.evaluate(s, columns(None, 0), NAMES, TRIPS)  # type: ignore[arg-type]
    assert never.reaction == "none" and never.detected_s is None and never.pump_off_s is None
    assert "reaction none, expected SAFE" in never.failures
    assert "detected never, bound 2 s" in never.failures


def test_no_fault_rows_must_not_trip_and_warnings_are_classified(tmp_path: Path) -> None:
    s = scenario(tmp_path, reaction="none")
    assert campaign.evaluate(s, columns(None, 0), NAMES, TRIPS).meets  # type: ignore[arg-type]
    tripped = campaign.evaluate(s, columns(6.0, BIT["LEVEL2_TIMEOUT"]), NAMES, TRIPS)  # type: ignore[arg-type]
    assert tripped.failures[0] == "went SAFE (LEVEL2_TIMEOUT) although no trip is expected"
    cols = columns(None, 0)
    cols["fault_bits"][600] = float(BIT["HIGH_HIGH"])
    assert campaign.evaluate(s, cols, NAMES, TRIPS).reaction == "degraded"  # type: ignore[arg-type]
    cols["fault_bits"][600] = float(BIT["E2E_ERRORS"])
    w = campaign.evaluate(s, cols, NAMES, TRIPS)  # type: ignore[arg-type]
    assert (w.reaction, w.check, w.detected_s) == ("warning", "E2E_ERRORS", pytest.approx(1.0))
    # A bit already present in the second before the injection is not a detection.
    cols["fault_bits"][450] = float(BIT["E2E_ERRORS"])
    assert campaign.evaluate(s, cols, NAMES, TRIPS).reaction == "none"  # type: ignore[arg-type]


def test_a_bit_of_another_branch_is_reported_not_crashed_on(tmp_path: Path) -> None:
    p = tmp_path / "x.toml"
    p.write_text(ROW.format(name="x", reaction="SAFE").replace('["LEVEL2_TIMEOUT"]', '["LEVEL2_TIMEOUT", "NOT_YET"]'))
    row = campaign.evaluate(load(str(p)), columns(6.0, BIT["LEVEL2_TIMEOUT"]), NAMES, TRIPS)
    assert row.meets  # detected by a check this build has
    late = campaign.evaluate(load(str(p)), columns(8.0, BIT["LEVEL2_TIMEOUT"]), NAMES, TRIPS)
    assert late.failures[-1] == "not in this build's controller_status_t.lcm: NOT_YET"


def test_table_outputs_and_docs_markers(tmp_path: Path) -> None:
    rows = [
        campaign.evaluate(scenario(tmp_path, name="a"), columns(6.0, BIT["LEVEL2_TIMEOUT"]), NAMES, TRIPS),  # type: ignore[arg-type]
        campaign.evaluate(scenario(tmp_path, name="b"), columns(None, 0), NAMES, TRIPS),  # type: ignore[arg-type]
    ]
    campaign.write_outputs(rows, tmp_path / "out")
    md = (tmp_path / "out" / "campaign.md").read_text()
    assert (
        "| LEVEL2 fail low | LEVEL2 sensor | 5.00 | 1.00 | LEVEL2_TIMEOUT | SAFE | 1.00 | 20.00 | 9.00 | 0.0 | met |"
        in md
    )
    assert "FAILED: reaction none, expected SAFE" in md
    assert "2 rows (2 faults, 0 without a fault): 1 meet their bounds; 1 of 2 faults detected" in md
    csv_text = (tmp_path / "out" / "campaign.csv").read_text().splitlines()
    assert csv_text[0] == ",".join(campaign.COLUMNS)
    data = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert [r["meets"] for r in data["rows"]] == [True, False]
    doc = tmp_path / "safety.md"
    doc.write_text(f"intro\n{campaign.BEGIN}\nold\n{campaign.END}\noutro\n")
    campaign.write_docs(rows, doc)
    text = doc.read_text()
    assert text.startswith("intro\n") and text.endswith("outro\n") and "old" not in text and "LEVEL2 fail low" in text
    doc.write_text("no markers\n")
    with pytest.raises(campaign.CampaignError, match="no campaign table markers"):
        campaign.write_docs(rows, doc)


def test_missing_telemetry_is_a_failed_row(tmp_path: Path) -> None:
    row = campaign.evaluate_run(scenario(tmp_path), tmp_path / "nothing")  # type: ignore[arg-type]
    assert not row.meets and "cannot read" in row.failures[0]
    assert math.isnan(row.max_h1_cm)


def test_shipped_catalogue_and_off_nominal_variants(tmp_path: Path) -> None:
    rows = campaign.catalogue()
    assert len([s for s in rows if s.expect and s.expect.fault_class != "none"]) >= 25
    # The CI slice over the bus: the rows only the bus or the processes can show (test_campaign_vcan.py).
    assert {s.name for s in campaign.catalogue("ci")} == {"level2_forged", "plant_killed"}
    nominal = next(s for s in rows if s.name == "nominal")
    variants = campaign.off_nominal_variants(nominal, tmp_path)
    assert len(variants) == 14
    v = next(x for x in variants if x.name == "nominal-a1+20")
    assert v.plant_set["model.a1"] == repr(round(14.3 * 1.2, 6))
    assert v.timeline == nominal.timeline and v.expect is not None and v.expect.reaction == "none"


def test_every_sil_row_meets_its_bounds_also_off_nominal(tmp_path: Path, build_dir: Path) -> None:
    """The campaign's rows that SIL can run (every fault that is not a bus-level injection or realtime), and the
    no-fault rows on the 14 off-nominal plants, each against its [expect] bounds: about a minute, no bus."""
    out = tmp_path / "campaign"
    r = subprocess.run(
        [str(REPO / "scripts" / "hil"), "campaign", "--sil", "--off-nominal", "--out", str(out)]
        + ["--build-dir", str(build_dir), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert "meet their bounds" in r.stderr
    rows = (out / "campaign.csv").read_text().splitlines()
    assert len(rows) - 1 >= 60  # 38 SIL-capable rows + 28 off-nominal variants
