"""PNG plots (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import config_doc, dbc  # noqa: E402

# The lines on the level plot: the plant's tank heights and the controller's high-high interlock level (defaults).
RIM_CM = sorted({config_doc.default_number("plant", "model.rim1"), config_doc.default_number("plant", "model.rim2")})
HH_CM = config_doc.default_number("controller", "supervisor.high_high")
# The paper's Fig. 9/10: PID blue dotted, fuzzy PID red solid.
_YLABEL = {"h2": "H2 (sensor)", "true_h2": "H2 (plant truth)"}
STYLE = {"pid": {"color": "tab:blue", "linestyle": ":"}, "fuzzy": {"color": "tab:red", "linestyle": "-"}}


def _shade_safe(ax: Any, t: np.ndarray, state: np.ndarray) -> None:
    safe = state == dbc.state_value("SAFE")
    if not np.any(safe):
        return
    edges = np.diff(np.concatenate([[0], safe.astype(int), [0]]))
    starts = np.nonzero(edges == 1)[0]
    ends = np.nonzero(edges == -1)[0] - 1
    for k, (a, b) in enumerate(zip(starts, ends, strict=True)):
        ax.axvspan(t[a], t[b], color="tab:orange", alpha=0.15, label="SAFE" if k == 0 else None)


def overview(cols: dict[str, np.ndarray], title: str, path: Path) -> None:
    """Levels, pump flow, gains and controller state over the whole run."""
    t = cols["t"]
    fig, axes = plt.subplots(4, 1, figsize=(11, 10), sharex=True, gridspec_kw={"height_ratios": [3, 2, 2, 1]})
    ax = axes[0]
    ax.plot(t, cols["setpoint"], "k--", lw=1, label="setpoint H2")
    ax.plot(t, cols["h1"], color="tab:green", lw=1.2, label="H1 (sensor)")
    ax.plot(t, cols["h2"], color="tab:blue", lw=1.2, label="H2 (sensor)")
    if np.any(np.isfinite(cols["true_h1"])):
        ax.plot(t, cols["true_h1"], color="tab:green", lw=0.8, ls=":", label="H1 (plant truth)")
        ax.plot(t, cols["true_h2"], color="tab:blue", lw=0.8, ls=":", label="H2 (plant truth)")
    ax.axhline(HH_CM, color="tab:orange", lw=0.8, ls="-.", label=f"high-high {HH_CM:g} cm")
    for rim in RIM_CM:
        ax.axhline(rim, color="tab:red", lw=0.8, label=f"rim {rim:g} cm")
    _shade_safe(ax, t, cols["state"])
    ax.set_ylabel("level, cm")
    ax.legend(loc="best", fontsize=7, ncol=2)
    ax.set_title(title)
    ax = axes[1]
    ax.plot(t, cols["q_cmd"], color="tab:purple", lw=1, label="Qp commanded")
    ax.plot(t, cols["q_pump_fb"], color="tab:gray", lw=1, label="Qp feedback (pump drive)")
    if np.any(np.isfinite(cols["true_q_pump"])):
        ax.plot(t, cols["true_q_pump"], color="k", lw=0.6, ls=":", label="Qp (plant truth)")
    _shade_safe(ax, t, cols["state"])
    ax.set_ylabel("flow, cm^3/s")
    ax.legend(loc="best", fontsize=7)
    ax = axes[2]
    ax.plot(t, cols["kp"], label="Kp")
    ax.plot(t, cols["ki"], label="Ki")
    ax.plot(t, cols["kd"], label="Kd")
    ax.set_ylabel("gains")
    ax.legend(loc="best", fontsize=7)
    ax = axes[3]
    ax.step(t, cols["state"], where="post", color="k", lw=1)
    names = dbc.state_names()
    ax.set_yticks(sorted(names), [names[k] for k in sorted(names)], fontsize=7)
    ax.set_ylim(min(names) - 0.5, max(names) + 0.5)
    ax.set_xlabel("controller time, s")
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def step_zoom(
    cols: dict[str, np.ndarray], step: dict[str, Any], threshold: float, title: str, path: Path, ycol: str = "h2"
) -> None:
    """One step: H2, setpoint, the settling band, rise and settling marks."""
    t = cols["t"]
    t0 = step["t_step"]
    t1 = step["t_end"]
    sel = (t >= t0 - 0.1 * (t1 - t0)) & (t <= t1)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(t[sel] - t0, cols["setpoint"][sel], "k--", lw=1, label="setpoint")
    ax.plot(t[sel] - t0, cols[ycol][sel], color="tab:blue", lw=1.2, label=_YLABEL[ycol])
    if "yfinal" in step and "yinit" in step:
        yf, yi = step["yfinal"], step["yinit"]
        band = threshold * abs(yf - yi)
        ax.axhspan(yf - band, yf + band, color="tab:green", alpha=0.15, label=f"{threshold:.0%} band")
        ts = step.get("settling_time_s")
        if ts is not None:
            ax.axvline(ts, color="tab:green", lw=0.8, label=f"settling {ts:.2f} s")
        if step.get("peak_time_s") is not None and step.get("overshoot_pct", 0) > 0:
            ax.plot(step["peak_time_s"], step["peak_cm"], "rv", label=f"peak, overshoot {step['overshoot_pct']:.1f} %")
    ax.set_xlabel("time after the step, s")
    ax.set_ylabel("level, cm")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def disturbance_zoom(
    cols: dict[str, np.ndarray], dist: dict[str, Any], title: str, path: Path, ycol: str = "h2"
) -> None:
    t = cols["t"]
    t0 = dist["t_start"]
    t1 = dist["t_end"]
    sel = (t >= t0 - 0.1 * (t1 - t0)) & (t <= t1)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax = axes[0]
    ax.plot(t[sel] - t0, cols["setpoint"][sel], "k--", lw=1, label="setpoint")
    ax.plot(t[sel] - t0, cols[ycol][sel], color="tab:blue", lw=1.2, label=_YLABEL[ycol])
    if "reference_cm" in dist:
        b = dist["recovery_band_cm"]
        ax.axhspan(
            dist["reference_cm"] - b,
            dist["reference_cm"] + b,
            color="tab:green",
            alpha=0.15,
            label=f"recovery band +-{b:g} cm",
        )
        if dist.get("recovery_time_s") is not None:
            ax.axvline(
                dist["recovery_time_s"],
                color="tab:green",
                lw=0.8,
                label=f"recovered after {dist['recovery_time_s']:.2f} s",
            )
    ax.set_ylabel("level, cm")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    axes[1].plot(t[sel] - t0, cols["q_cmd"][sel], color="tab:purple", lw=1, label="Qp commanded")
    axes[1].set_ylabel("flow, cm^3/s")
    axes[1].set_xlabel("time after the change, s")
    axes[1].legend(loc="best", fontsize=8)
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare_overlay(runs: dict[str, dict[str, np.ndarray]], title: str, path: Path) -> None:
    """Like the paper's Fig. 9/10: H2 of each controller, then pump flow and the scheduled gains."""
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True, gridspec_kw={"height_ratios": [3, 2, 2]})
    first = next(iter(runs.values()))
    axes[0].plot(first["t"], first["setpoint"], "k--", lw=1, label="setpoint")
    for name, cols in runs.items():
        style = STYLE.get(name, {})
        label = "PID" if name == "pid" else "fuzzy PID" if name == "fuzzy" else name
        axes[0].plot(cols["t"], cols["h2"], lw=1.4, label=f"H2, {label}", **style)
        axes[1].plot(cols["t"], cols["q_cmd"], lw=1.1, label=f"Qp commanded, {label}", **style)
        for gain, color in (("kp", "tab:blue"), ("ki", "tab:green"), ("kd", "tab:purple")):
            axes[2].plot(
                cols["t"],
                cols[gain],
                lw=1.0,
                color=color,
                linestyle=style.get("linestyle", "-"),
                label=f"{gain.capitalize()}, {label}",
            )
    axes[0].set_ylabel("H2, cm")
    axes[0].set_title(title)
    axes[1].set_ylabel("flow, cm^3/s")
    axes[2].set_ylabel("gains in use")
    axes[2].set_xlabel("controller time, s")
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
