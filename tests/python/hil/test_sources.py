"""The tables hiltools derives from the project's single sources (issue 9): LCM channel names, fault bits,
value tables, configuration defaults and the telemetry.csv layout."""

from __future__ import annotations

import json
import re
import subprocess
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
    assert lcmtypes.describe_faults(0x8000) == "0x8000 (bit15)"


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
    assert scenario.PUMP_FAULTS == ("none", "stuck", "dead")
    assert scenario.SENSOR_FAULTS == ("none", "stuck", "dropout", "spike", "drift", "bad_crc", "wrong_counter")
    with pytest.raises(config_doc.ConfigDocError, match="no key 'model.rim3'"):
        config_doc.key("plant", "model.rim3")
    with pytest.raises(config_doc.ConfigDocError, match="not a number"):
        config_doc.default_number("plant", "model.type")


@pytest.mark.parametrize("process, exe", [("plant", "tank-plant"), ("controller", "tank-controller")])
def test_key_tables_read_are_what_the_binaries_print(
    process: str, exe: str, build_dir: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    binary = build_dir / "bin" / exe
    if not binary.exists():
        pytest.skip(f"{binary} not built")
    printed = tmp_path / f"config-{process}.md"
    printed.write_text(
        subprocess.run([str(binary), "--help-config"], capture_output=True, text=True, check=True).stdout
    )
    from_docs = config_doc.keys(process)
    monkeypatch.setitem(config_doc.DOCS, process, printed)
    config_doc.keys.cache_clear()
    try:
        assert config_doc.keys(process) == from_docs
    finally:
        monkeypatch.undo()
        config_doc.keys.cache_clear()


def test_a_key_table_in_another_format_is_an_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    bad = tmp_path / "config-plant.md"
    bad.write_text("# keys\n\n- rim1: 30\n")
    monkeypatch.setitem(config_doc.DOCS, "plant", bad)
    config_doc.keys.cache_clear()
    try:
        with pytest.raises(config_doc.ConfigDocError, match="no key rows found"):
            config_doc.keys("plant")
    finally:
        monkeypatch.undo()
        config_doc.keys.cache_clear()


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
