"""The summary and plots of a study (``hil sweep``): percentiles, worst cases and failure rates per grid
combination, histograms, metric against parameter, and the envelope of the trajectories.

Everything is computed from the table's rows (pure functions of the rows, checked by the host tests), so a
summary written again from the same table is the same.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .study import Study

PERCENTILES = (5, 25, 50, 75, 95)
WORST = 5
# Metrics where larger is worse (the worst case is the largest); the rest are reported but not ranked.
_WORSE_WHEN_LARGE = ("overshoot_pct", "settling_time_s", "recovery_time_s", "max_true_h1_cm", "iae", "peak_deviation")


def default_metrics(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Overshoot and settling of each step, recovery and peak deviation of each disturbance, max H1 and H2."""
    cols: dict[str, None] = {}
    for r in rows:
        for k in r:
            if (
                (k.startswith("step") and k.endswith(("_overshoot_pct", "_settling_time_s")))
                or (k.startswith("dist") and k.endswith(("_recovery_time_s", "_peak_deviation_cm")))
                or k in ("max_true_h1_cm", "max_true_h2_cm")
            ):
                cols.setdefault(k, None)
    return list(cols)


def group_key(study: Study, row: dict[str, Any]) -> str:
    return ", ".join(f"{g}={row.get(g)}" for g in study.group_by) if study.group_by else "all"


def groups(study: Study, rows: Sequence[dict[str, Any]]) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    for i, r in enumerate(rows):
        out.setdefault(group_key(study, r), []).append(i)
    return out


def _values(rows: Sequence[dict[str, Any]], idx: Sequence[int], col: str) -> np.ndarray:
    v = [rows[i].get(col) for i in idx]
    return np.array([float(x) for x in v if isinstance(x, (int, float)) and not isinstance(x, bool)], dtype=float)


def _rate(rows: Sequence[dict[str, Any]], idx: Sequence[int], test: Any) -> float:
    return sum(1 for i in idx if test(rows[i])) / len(idx) if idx else float("nan")


def failure_rates(rows: Sequence[dict[str, Any]], idx: Sequence[int]) -> dict[str, Any]:
    """Shares of the runs: failed to run, tripped to SAFE (and by cause), spilled, never settled, not recovered."""
    causes: dict[str, int] = {}
    for i in idx:
        if rows[i].get("tripped"):
            c = str(rows[i].get("safe_cause_names") or "?")
            causes[c] = causes.get(c, 0) + 1
    step_cols = sorted({k for i in idx for k in rows[i] if k.startswith("step") and k.endswith("_settled")})
    dist_cols = sorted({k for i in idx for k in rows[i] if k.startswith("dist") and k.endswith("_recovered")})
    return {
        "runs": len(idx),
        "error": _rate(rows, idx, lambda r: bool(r.get("error"))),
        "tripped": _rate(rows, idx, lambda r: bool(r.get("tripped"))),
        "trip_causes": dict(sorted(causes.items(), key=lambda x: -x[1])),
        "spilled": _rate(rows, idx, lambda r: bool(r.get("spilled"))),
        "not_settled": {c: _rate(rows, idx, lambda r, c=c: r.get(c) is False) for c in step_cols},
        "not_recovered": {c: _rate(rows, idx, lambda r, c=c: r.get(c) is False) for c in dist_cols},
    }


def percentiles(rows: Sequence[dict[str, Any]], idx: Sequence[int], col: str) -> dict[str, Any]:
    v = _values(rows, idx, col)
    out: dict[str, Any] = {"n": int(v.size)}
    if v.size:
        out.update(min=float(v.min()), mean=float(v.mean()), max=float(v.max()))
        for p in PERCENTILES:
            out[f"p{p}"] = float(np.percentile(v, p))
    return out


def worst(rows: Sequence[dict[str, Any]], idx: Sequence[int], col: str, params: Sequence[str]) -> list[dict[str, Any]]:
    """The WORST runs on col (largest; by absolute value for deviations); ties in run order."""
    scored = []
    for i in idx:
        v = rows[i].get(col)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            scored.append((-abs(float(v)) if "deviation" in col else -float(v), rows[i]["run"], i))
    scored.sort()
    return [
        {"run": rows[i]["run"], col: rows[i][col], **{p: rows[i].get(p) for p in params}} for _, _, i in scored[:WORST]
    ]


def summary(study: Study, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    metrics = list(study.report_metrics) or default_metrics(rows)
    params = [p.name for p in study.params if p.kind != "fixed"]
    out: dict[str, Any] = {"study": study.name, "runs": len(rows), "metrics": metrics, "groups": {}}
    for g, idx in groups(study, rows).items():
        entry: dict[str, Any] = {"failures": failure_rates(rows, idx), "metrics": {}, "worst": {}}
        for m in metrics:
            entry["metrics"][m] = percentiles(rows, idx, m)
            if m.endswith(_WORSE_WHEN_LARGE) or "deviation" in m:
                entry["worst"][m] = worst(rows, idx, m, params)
        out["groups"][g] = entry
    return out


def _f(x: Any, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def markdown(study: Study, s: dict[str, Any]) -> str:
    L = [
        f"# Study {study.name}",
        "",
        study.description,
        "",
        f"{s['runs']} runs; base scenario `{study.base.name}`; "
        f"sampler {study.sampler}, seed {study.seed}, {study.samples} point(s) per grid combination.",
        "",
    ]
    L += [
        "## Failure rates",
        "",
        "| group | runs | no result | SAFE trip | spilled | not settled | not recovered | trip causes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g, e in s["groups"].items():
        f = e["failures"]
        ns = max(f["not_settled"].values(), default=0.0)
        nr = max(f["not_recovered"].values(), default=0.0)
        causes = "; ".join(f"{k}: {v}" for k, v in f["trip_causes"].items()) or "-"
        L.append(
            f"| {g} | {f['runs']} | {f['error']:.1%} | {f['tripped']:.1%} | {f['spilled']:.1%} | {ns:.1%} "
            f"| {nr:.1%} | {causes} |"
        )
    for m in s["metrics"]:
        L += [
            "",
            f"## {m}",
            "",
            "| group | n | min | p5 | p25 | median | p75 | p95 | max | mean |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for g, e in s["groups"].items():
            q = e["metrics"][m]
            L.append(
                f"| {g} | {q['n']} | "
                + " | ".join(_f(q.get(k), 3) for k in ("min", "p5", "p25", "p50", "p75", "p95", "max", "mean"))
                + " |"
            )
    L += ["", "## Worst cases", ""]
    for g, e in s["groups"].items():
        for m, runs in e["worst"].items():
            if runs:
                cells = "; ".join(
                    f"run {w['run']} ({_f(w[m], 3)}: "
                    + ", ".join(
                        f"{k}={_f(v, 4)}" for k, v in w.items() if k not in ("run", m) and k not in study.group_by
                    )
                    + ")"
                    for w in runs[:3]
                )
                L.append(f"- {g}, {m}: {cells}")
    return "\n".join(L) + "\n"


def _clean(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


# ---- plots ----------------------------------------------------------------------------------------------------


def _short(g: str) -> str:
    return g.replace("variant=", "")


def histograms(study: Study, rows: Sequence[dict[str, Any]], metrics: Sequence[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gs = groups(study, rows)
    n = len(metrics)
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5.0 * cols, 3.4 * nrows), squeeze=False)
    for ax, m in zip(axes.flat, metrics, strict=False):
        allv = _values(rows, range(len(rows)), m)
        if allv.size == 0:
            ax.set_title(f"{m}: no values")
            continue
        lo, hi = float(np.min(allv)), float(np.max(allv))
        bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 31)
        for g, idx in gs.items():
            v = _values(rows, idx, m)
            if v.size:
                ax.hist(v, bins=bins, histtype="step", linewidth=1.4, label=_short(g))
        ax.set_title(m, fontsize=9)
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{study.name}: distributions over {len(rows)} runs", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def versus(
    study: Study, rows: Sequence[dict[str, Any]], metrics: Sequence[str], params: Sequence[str], path: Path
) -> None:
    """Each metric against each varied numeric parameter: points per group (lines for a grid parameter)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gs = groups(study, rows)
    fig, axes = plt.subplots(
        len(metrics), len(params), figsize=(3.2 * len(params) + 1, 2.6 * len(metrics)), squeeze=False
    )
    for i, m in enumerate(metrics):
        for j, p in enumerate(params):
            ax = axes[i][j]
            for g, idx in gs.items():
                xs, ys = [], []
                for k in idx:
                    x, y = rows[k].get(p), rows[k].get(m)
                    if isinstance(x, (int, float)) and isinstance(y, (int, float)) and y is not None:
                        xs.append(float(x))
                        ys.append(float(y))
                if p in {q.name for q in study.grid}:
                    order = np.argsort(xs)
                    ax.plot(np.array(xs)[order], np.array(ys)[order], marker="o", markersize=3, label=_short(g))
                else:
                    ax.scatter(xs, ys, s=3, alpha=0.5, label=_short(g))
            if i == len(metrics) - 1:
                ax.set_xlabel(p, fontsize=8)
            if j == 0:
                ax.set_ylabel(m, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=6, markerscale=3)
    fig.suptitle(f"{study.name}: metrics against parameters", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def envelope(
    study: Study, rows: Sequence[dict[str, Any]], trajectories: Sequence[dict[str, list[float]]], path: Path
) -> None:
    """H2 of every run of each group: median, 5-95 % band and min-max envelope over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gs = groups(study, rows)
    n = len(gs)
    cols = min(4, n)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.0 * nrows), squeeze=False, sharey=True)
    relative = False
    for ax, (g, idx) in zip(axes.flat, gs.items(), strict=False):
        trs = [trajectories[i] for i in idx if trajectories[i].get("t")]
        if not trs:
            ax.set_title(f"{_short(g)}: no trajectory", fontsize=8)
            continue
        m = min(len(tr["t"]) for tr in trs)
        t = np.array(trs[0]["t"][:m])
        h = np.array([tr["h2"][:m] for tr in trs], dtype=float)
        if np.ptp(h[:, 0]) > 1e-3:  # runs from different levels (an operating-point sweep): from where each began
            h = h - h[:, :1]
            relative = True
        ax.fill_between(t, np.nanmin(h, axis=0), np.nanmax(h, axis=0), color="C0", alpha=0.15, label="min-max")
        ax.fill_between(
            t, np.nanpercentile(h, 5, axis=0), np.nanpercentile(h, 95, axis=0), color="C0", alpha=0.35, label="5-95 %"
        )
        ax.plot(t, np.nanmedian(h, axis=0), color="C0", linewidth=1.2, label="median")
        ax.set_title(f"{_short(g)} ({len(trs)} runs)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    axes.flat[0].set_ylabel("H2 - H2(0) (truth), cm" if relative else "H2 (truth), cm")
    fig.suptitle(f"{study.name}: envelope of H2 over the runs", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write(
    study: Study,
    rows: Sequence[dict[str, Any]],
    trajectories: Sequence[dict[str, list[float]]],
    out: Path,
    plots: bool = True,
) -> dict[str, Any]:
    s = summary(study, rows)
    (out / "summary.json").write_text(json.dumps(_clean(s), indent=1) + "\n")
    (out / "summary.md").write_text(markdown(study, s))
    if plots:
        metrics = s["metrics"][:9]
        if metrics:
            histograms(study, rows, metrics, out / f"study_{study.name}_hist.png")
        params = [p.name for p in study.params if p.kind != "fixed" and p.name != "variant" and p.kind != "choice"]
        if metrics and params:
            versus(study, rows, metrics[:6], params[:8], out / f"study_{study.name}_vs.png")
        envelope(study, rows, trajectories, out / f"study_{study.name}_envelope.png")
    return s
