"""The tables hiltools derives from the project's single sources (issue 9): LCM channel names, fault bits,
value tables, configuration defaults and the telemetry.csv layout."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hiltools import config_doc, dbc, lcmtypes, scenario, telemetry

from .conftest import REPO

# telemetry.csv's header as recorded by the goldens: derived now, it must not move.
CSV_HEADER = (
    "t,cycle,setpoint,h1,h2,error,q_cmd,q_pump_fb,kp,ki,kd,p_term,i_term,d_term,state,algorithm,pump_enable,"
    "fault_bits,safe_cause,fuzzy_no_rule_count,period_jitter_us,compute_time_us,overruns,state_name,true_h1,true_h2,"
    "true_q_pump,true_q_cmd,q12,qd1,qd2,a1,a2,a3,spilled1,spilled2,overflow1,overflow2,sensor1_fault,sensor2_fault,"
    "pump_watchdog_tripped"
)


def test_channel_names_are_the_json_file() -> None:
    data = json.loads((REPO / "protocol" / "lcm" / "channels.json").read_text())
    assert lcmtypes.CH_STATUS == data["CONTROLLER_STATUS"]
    assert lcmtypes.CH_CMD == data["CONTROLLER_CMD"]
    assert lcmtypes.CH_BUS == data["BUS_STATS"]
    assert lcmtypes.CH_TRUTH == data["PLANT_TRUTH"]
    assert len({lcmtypes.CH_STATUS, lcmtypes.CH_CMD, lcmtypes.CH_BUS, lcmtypes.CH_TRUTH}) == 4


def test_fault_bits_are_the_lcm_constants() -> None:
    text = (REPO / "protocol" / "lcm" / "controller_status_t.lcm").read_text()
    consts = {n: int(v, 16) for n, v in re.findall(r"const int32_t FAULT_(\w+) = (0x[0-9A-Fa-f]+);", text)}
    trip = consts.pop("TRIP_MASK")
    assert lcmtypes.fault_names() == {v: n for n, v in consts.items()}
    assert lcmtypes.trip_mask() == trip
    assert lcmtypes.describe_faults(0x6) == "0x6 (LEVEL2_TIMEOUT, PUMP_FB_TIMEOUT)"
    assert lcmtypes.describe_faults(0x80000000) == "0x80000000 (bit31)"


def test_states_and_algorithms_come_from_the_dbc_and_the_controller_config() -> None:
    assert dbc.state_names() == {0: "INIT", 1: "WAIT_FOR_NODES", 2: "RUN", 3: "SAFE"}
    assert dbc.state_value("SAFE") == 3
    with pytest.raises(LookupError, match="no value 'PANIC'"):
        dbc.state_value("PANIC")
    assert dbc.algorithm_names() == {0: "pid", 1: "fuzzy", 2: "scheduled_pid"}
    assert dbc.value_table("CTRL_STATUS", "Algorithm") == {0: "PID", 1: "FUZZY_PID", 2: "SCHEDULED_PID"}


def test_limits_and_choices_come_from_the_processes_key_tables() -> None:
    assert (scenario.RIM1_CM, scenario.RIM2_CM, scenario.QMAX_CM3S) == (30.0, 30.0, 300.0)
    assert config_doc.default_number("controller", "supervisor.high_high") == 28.0
    assert scenario.TIME_MODES == ("lockstep", "realtime", "scaled")
    assert scenario.PLANT_MODELS == ("nonlinear", "linear")
    assert scenario.ALGORITHMS == ("pid", "fuzzy", "scheduled_pid")
    assert scenario.PUMP_FAULTS == ("none", "stuck", "dead", "runaway", "reversed")
    assert scenario.SENSOR_FAULTS == (
        "none",
        "stuck",
        "dropout",
        "spike",
        "drift",
        "bad_crc",
        "wrong_counter",
        "fail_low",
        "fail_high",
        "noise",
        "delay",
        "offset",
        "gain",
        "wire_break",
    )
    with pytest.raises(config_doc.ConfigDocError, match="no key 'model.rim3'"):
        config_doc.key("plant", "model.rim3")
    with pytest.raises(config_doc.ConfigDocError, match="not a number"):
        config_doc.default_number("plant", "model.type")


# | `key` | type | `default` | allowed | unit | run-time | description |  (docs/config-*.md, for people)
_MD_SECTION = re.compile(r"^## \[([a-z0-9_]+)\]\s*$")
_MD_ROW = re.compile(r"^\| `([a-z0-9_]+)` \| ([a-z]+) \| `?([^`|]*)`? \| ([^|]*) \| ([^|]*) \| (yes|no) \| ")


def _markdown_rows(path: Path) -> dict[str, tuple[str, str, str, bool]]:
    rows: dict[str, tuple[str, str, str, bool]] = {}
    section = None
    for line in path.read_text().splitlines():
        m = _MD_SECTION.match(line)
        if m:
            section = m.group(1)
        m = _MD_ROW.match(line)
        if m and section is not None:
            rows[f"{section}.{m.group(1)}"] = (m.group(2), m.group(3).strip(), m.group(5).strip(), m.group(6) == "yes")
    return rows


@pytest.mark.parametrize("process", ["plant", "controller"])
def test_key_tables_are_the_binaries_json_and_match_the_committed_docs(process: str) -> None:
    if not config_doc.executable(process).exists():
        pytest.skip(f"{config_doc.executable(process)} not built")
    config_doc.keys.cache_clear()
    table = config_doc.keys(process)
    # Every key of the Markdown reference is in the JSON with the same type, default, unit and run-time flag.
    md = _markdown_rows(REPO / "docs" / f"config-{process}.md")
    assert md and list(md) == list(table)
    for name, (type_, default, unit, runtime) in md.items():
        k = table[name]
        assert (k.type, k.default if k.default else "(empty)", k.unit, k.runtime) == (type_, default, unit, runtime)
        if k.type == "enum":
            assert k.choices is not None and ", ".join(k.choices) == k.allowed
        if k.type in ("double", "int") and k.minimum is not None and k.maximum is not None:
            assert k.minimum <= k.maximum


def test_the_auto_keyword_of_a_double_key_is_in_the_table() -> None:
    if not config_doc.executable("controller").exists():
        pytest.skip("tank-controller not built")
    tt = config_doc.key("controller", "pid.tt")
    assert (tt.type, tt.default, tt.auto_word, tt.unit) == ("double", "auto", "auto", "s")
    assert tt.minimum == 0.001 and tt.maximum == 1000.0
    with pytest.raises(config_doc.ConfigDocError, match="defaults to 'auto', not a number"):
        config_doc.default_number("controller", "pid.tt")


def test_missing_executables_are_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("TANK_BUILD_DIR", str(tmp_path))
    config_doc.keys.cache_clear()
    try:
        with pytest.raises(config_doc.ConfigDocError, match=r"tank-plant: not built; .*scripts/setup"):
            config_doc.keys("plant")
    finally:
        monkeypatch.undo()
        config_doc.keys.cache_clear()


def test_a_failing_or_changed_executable_is_an_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "tank-plant"
    monkeypatch.setenv("TANK_BUILD_DIR", str(tmp_path))
    try:
        fake.write_text("#!/bin/sh\necho 'tank-plant: unknown option' >&2\nexit 2\n")
        fake.chmod(0o755)
        config_doc.keys.cache_clear()
        with pytest.raises(config_doc.ConfigDocError, match="exit status 2: tank-plant: unknown option"):
            config_doc.keys("plant")
        fake.write_text("#!/bin/sh\necho '# keys'\n")
        config_doc.keys.cache_clear()
        with pytest.raises(config_doc.ConfigDocError, match="not the JSON key table"):
            config_doc.keys("plant")
    finally:
        monkeypatch.undo()
        config_doc.keys.cache_clear()
    with pytest.raises(config_doc.ConfigDocError, match="no keys found"):
        config_doc.parse('{"program": "tank-plant", "keys": []}', "test")
    with pytest.raises(config_doc.ConfigDocError, match="lacks one of"):
        config_doc.parse('{"keys": [{"section": "model", "key": "rim1"}]}', "test")
    with pytest.raises(ValueError, match="allowed: plant, controller"):
        config_doc.executable("hmi")


def test_telemetry_columns_are_derived_in_todays_order() -> None:
    layout = telemetry.columns()
    assert ",".join(layout.csv) == CSV_HEADER
    assert layout.integers == {
        "cycle",
        "state",
        "algorithm",
        "pump_enable",
        "fault_bits",
        "safe_cause",
        "fuzzy_no_rule_count",
        "overruns",
        "overflow1",
        "overflow2",
        "sensor1_fault",
        "sensor2_fault",
        "pump_watchdog_tripped",
    }
    assert dict(layout.status)["q_pump_fb"] == "q_pump_fb_cm3s" and dict(layout.truth)["true_q_pump"] == "q_pump_cm3s"
