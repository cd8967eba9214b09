"""The comparison text of `hil compare`: Table III beside ours and the generated sentences."""

from __future__ import annotations

import numpy as np

from hiltools import compare
from hiltools.scenario import load


def step(os_: float, rise: float, settle: float | None, sse: float) -> dict:
    return {
        "t_step": 5.0,
        "t_end": 85.0,
        "setpoint_from": 9.0,
        "setpoint_to": 10.0,
        "overshoot_pct": os_,
        "rise_time_s": rise,
        "settling_time_s": settle,
        "settled": settle is not None,
        "steady_state_error": sse,
    }


def dist(recovered: bool) -> dict:
    return {
        "t_start": 5.0,
        "t_end": 45.0,
        "change": "disturbance.qd2 = -20.0",
        "reference_cm": 9.0,
        "peak_deviation_cm": -0.6,
        "peak_time_s": 3.0,
        "recovery_time_s": 20.0 if recovered else None,
        "recovered": recovered,
        "recovery_band_cm": 0.05,
        "iae": 5.0,
    }


def test_table_and_sentences_for_the_linear_step() -> None:
    metrics = {
        "pid": {"steps": [step(43.1, 5.35, 70.5, 0.0057)], "disturbances": []},
        "fuzzy": {"steps": [step(0.0, 5.73, 22.1, 0.0004)], "disturbances": []},
    }
    text = "\n".join(compare.compare_text("paper_step_linear", load("paper_step_linear"), metrics, "p.png"))
    assert "| PID | 28 % | 43.1 % | 3.72 s | 5.35 s | 24.9 s | 70.5 s | 0 cm | 0.0057 cm |" in text
    assert "| fuzzy PID | 0 % | 0.0 % | 9.95 s | 5.73 s | 16 s | 22.1 s |" in text
    assert (
        "PID: overshoot 43.10 %, above the paper's 28 %; NOTES.md recomputes 35.1 % (eq. (26) alone) and 51.5 %" in text
    )
    assert "ours on that linear plant with the lag is close to 69 s" in text  # settling 70.5 s vs NOTES' 69 s
    assert "no overshoot (yes: 0.00 %)" in text
    assert "a slower rise than the PID (yes: 5.73 s vs 5.35 s)" in text
    assert "a shorter settling time than the PID (yes: 22.1 s vs 70.5 s)" in text
    assert "![PID vs fuzzy PID, paper_step_linear](p.png)" in text


def test_unsettled_and_nonzero_error_are_explained() -> None:
    assert "did not settle within the 2 % band" in compare.sentence("pid", "settling_time_s", None, "nonlinear")
    assert "where the paper reports 0" in compare.sentence("fuzzy", "steady_state_error", 0.2, "nonlinear")
    assert "close to the paper's 28 %" in compare.sentence("pid", "overshoot_pct", 29.0, "nonlinear")


def test_disturbance_sentences_compare_with_fig_10() -> None:
    metrics = {"pid": {"steps": [], "disturbances": [dist(True)]}, "fuzzy": {"steps": [], "disturbances": [dist(True)]}}
    t = np.arange(0.0, 85.0, 0.01)
    cols = {a: {"t": t, "ki": np.full_like(t, 3.5)} for a in ("pid", "fuzzy")}
    pid, fuzzy = compare.disturbance_sentences(metrics, cols)
    assert "the paper's PID returned to the setpoint (Fig. 10): same" in pid
    assert "the paper's fuzzy PID did not return to the setpoint (Fig. 10): different" in fuzzy
    assert "kept Ki >= 3.5 throughout" in fuzzy
    metrics["fuzzy"]["disturbances"] = [dist(False)]
    _, fuzzy = compare.disturbance_sentences(metrics, cols)
    assert "did not get back within +-0.05 cm" in fuzzy and ": same" in fuzzy


def test_a_disturbance_without_effect_is_called_so() -> None:
    d = dist(True)
    d.update(peak_deviation_cm=0.014, recovery_time_s=0.0, effect=False)
    metrics = {"pid": {"steps": [], "disturbances": [d]}, "fuzzy": {"steps": [], "disturbances": []}}
    (text,) = compare.disturbance_sentences(metrics, None)
    assert "no measurable effect on H2 (peak +0.014 cm, inside the +-0.05 cm band)" in text
    assert "check that the plant model applies this change" in text
