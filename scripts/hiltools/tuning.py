"""PID tuning rules: from a FOPDT/SOPDT model (or the ultimate point) to controller gains (docs/tuning.md).

Every rule returns a ``Tuning``: the gains in the form the rule is published in, converted to the parallel gains
of the controller (controller/algorithms/pid.h: u = Kp e + Ki integral(e) + Kd de/dt, Kp in cm^3/s per cm,
Ki per cm s, Kd per cm/s). Forms:

    ideal (ISA)   Kc (1 + 1/(Ti s) + Td s)           -> Kp = Kc,               Ki = Kc/Ti,  Kd = Kc Td
    series        Kc (1 + 1/(Ti s)) (1 + Td s)        -> Kp = Kc (1 + Td/Ti),  Ki = Kc/Ti,  Kd = Kc Td

A linearisation (``tank-plant linearize --json``) is first reduced to FOPDT or SOPDT by Skogestad's half rule.
"""

from __future__ import annotations

import configparser
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize  # type: ignore[import-untyped]

from .identify import IdentifyError, Model, model_from_dict

RULES = ("simc", "lambda", "imc", "zn", "tl", "cc")
TYPES = ("pi", "pid")
DERIVS = ("on_error", "on_measurement")


class TuningError(ValueError):
    """A model or rule that gives no controller (e.g. no ultimate point); the message says why."""


@dataclass(frozen=True)
class Tuning:
    rule: str
    type: str  # "pi" or "pid"
    form: str  # the rule's own form: "ideal" or "series"
    kc: float  # cm^3/s per cm
    ti_s: float
    td_s: float
    note: str = ""
    params: dict[str, float] = field(default_factory=dict)  # tau_c, Ku, Tu, ... as used

    @property
    def parallel(self) -> tuple[float, float, float]:
        """(Kp, Ki, Kd) of the controller's parallel form."""
        return to_parallel(self.kc, self.ti_s, self.td_s, self.form)


def to_parallel(kc: float, ti_s: float, td_s: float, form: str) -> tuple[float, float, float]:
    """Parallel gains (Kp, Ki, Kd) of an ideal or series PID (Ti = inf: no integral action)."""
    ki = 0.0 if math.isinf(ti_s) else kc / ti_s
    if form == "ideal":
        return kc, ki, kc * td_s
    if form == "series":
        kp = kc if math.isinf(ti_s) else kc * (1.0 + td_s / ti_s)
        return kp, ki, kc * td_s
    raise TuningError(f"form {form!r}: allowed: ideal, series")


def series_to_ideal(kc: float, ti_s: float, td_s: float) -> tuple[float, float, float]:
    """The ideal-form (Kc', Ti', Td') of a series PID: Kc' = Kc (1 + Td/Ti), Ti' = Ti + Td, Td' = Ti Td/(Ti + Td)."""
    return kc * (1.0 + td_s / ti_s), ti_s + td_s, ti_s * td_s / (ti_s + td_s)


def parallel_to_ideal(kp: float, ki: float, kd: float) -> tuple[float, float, float]:
    """(Kc, Ti, Td) of parallel gains; Ti = inf without integral action."""
    ti = math.inf if ki <= 0 else kp / ki
    return kp, ti, kd / kp if kp > 0 else 0.0


# ---- model reduction ------------------------------------------------------------------------------------------


def half_rule(lags_s: list[float], delay_s: float, gain: float, order: int) -> Model:
    """Skogestad's half rule (2003, section 3): the largest neglected lag is split half to the smallest lag kept,
    half to the dead time; the smaller ones go to the dead time whole."""
    lags = sorted((x for x in lags_s if x > 0), reverse=True)
    if len(lags) < order:
        lags += [0.0] * (order - len(lags))
    if order == 1:
        tau1 = lags[0] + (lags[1] / 2 if len(lags) > 1 else 0.0)
        theta = delay_s + (lags[1] / 2 if len(lags) > 1 else 0.0) + sum(lags[2:])
        return Model("fopdt", gain, tau1, 0.0, theta, note="half rule")
    tau2 = lags[1] + (lags[2] / 2 if len(lags) > 2 else 0.0)
    theta = delay_s + (lags[2] / 2 if len(lags) > 2 else 0.0) + sum(lags[3:])
    return Model("sopdt", gain, lags[0], tau2, theta, note="half rule")


def reduce_linearization(lin: dict[str, Any], order: int, period_s: float | None = None) -> Model:
    """FOPDT (order 1) or SOPDT (2) of q_cmd -> H2 from ``tank-plant linearize --json``: the three real lags
    (-1/pole), the sensor delay and half a sample period (the hold) as dead time, by the half rule."""
    try:
        poles = [float(p) for p in lin["poles"]]
        gain = float(lin["dc_gain_h2_cm_per_cm3s"])
        h = float(lin.get("sample_period_s", 0.0)) if period_s is None else period_s
        delay = float(lin.get("sensor_delay_s", 0.0)) + 0.5 * h
    except (KeyError, TypeError, ValueError) as exc:
        raise TuningError(f"not a tank-plant linearize --json object: {exc}") from None
    if any(p >= 0 for p in poles):
        raise TuningError(f"the linearisation has a pole at or right of 0 ({poles}): no FOPDT/SOPDT reduction")
    m = half_rule([-1.0 / p for p in poles], delay, gain, order)
    lags = ", ".join(f"{-1 / p:.4g}" for p in poles)
    note = (
        f"half rule on the linearisation at H2 = {lin.get('h2_cm')} cm (lags {lags}"
        f" s, sensor delay {lin.get('sensor_delay_s', 0)} s + h/2 = {0.5 * h:g} s)"
    )
    return Model(m.kind, m.gain_cm_per_cm3s, m.tau1_s, m.tau2_s, m.dead_time_s, note=note)


def load_model(path: Path, order: int | None = None) -> tuple[Model, dict[str, Any] | None]:
    """An identify model (JSON or TOML), or a linearisation reduced to SOPDT (order 2, the default) or FOPDT.
    Returns the model and, for a linearisation, the linearisation itself."""
    import tomllib

    try:
        text = path.read_text()
    except OSError as exc:
        raise TuningError(f"{path}: {exc.strerror}") from None
    try:
        d = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise TuningError(f"{path}: not JSON/TOML: {exc}") from None
    if "tf" in d and "poles" in d:
        return reduce_linearization(d, order or 2), d
    try:
        m = model_from_dict(d)
    except IdentifyError as exc:
        raise TuningError(f"{path}: {exc}") from None
    if order == 2 and m.kind == "fopdt":
        raise TuningError(f"{path}: a FOPDT model has no second time constant for --order 2")
    if order == 1 and m.kind == "sopdt":
        m = half_rule([m.tau1_s, m.tau2_s], m.dead_time_s, m.gain_cm_per_cm3s, 1)
    return m, None


# ---- the ultimate point -------------------------------------------------------------------------------------


def ultimate_point(freq: Any, w_lo: float = 1e-4, w_hi: float = 1e3) -> tuple[float, float]:
    """(Ku, Tu) of a stable plant with frequency response freq(w): the first frequency where its (unwrapped)
    phase reaches -180 degrees; Ku = 1/|G| there, Tu = 2 pi / w."""
    w = np.logspace(math.log10(w_lo), math.log10(w_hi), 4000)
    g = freq(w)
    ph = np.unwrap(np.angle(g))
    below = np.nonzero(ph <= -math.pi)[0]
    if below.size == 0 or below[0] == 0:
        raise TuningError("the model's phase never reaches -180 degrees: it has no ultimate point (use --ku/--tu)")
    i = int(below[0])

    def phase(x: float) -> float:
        # Continue the unwrapped phase from the bracket's lower end.
        p = float(np.angle(freq(np.array([x]))[0]))
        while p > ph[i - 1] + math.pi:
            p -= 2 * math.pi
        while p < ph[i - 1] - math.pi:
            p += 2 * math.pi
        return p + math.pi

    w180 = float(scipy.optimize.brentq(phase, w[i - 1], w[i], xtol=1e-12))
    return 1.0 / float(abs(freq(np.array([w180]))[0])), 2.0 * math.pi / w180


# ---- rules ---------------------------------------------------------------------------------------------------


def simc(m: Model, tau_c: float | None = None) -> Tuning:
    """Skogestad (2003) SIMC: Kc = tau1 / (k (tau_c + theta)), tau_I = min(tau1, 4 (tau_c + theta)); SOPDT adds
    tau_D = tau2 (series form). Default tau_c = theta ("tight" control)."""
    tc = m.dead_time_s if tau_c is None else tau_c
    if tc + m.dead_time_s <= 0:
        raise TuningError("SIMC needs tau_c + theta > 0: give --tau-c for a model without dead time")
    kc = m.tau1_s / (m.gain_cm_per_cm3s * (tc + m.dead_time_s))
    ti = min(m.tau1_s, 4.0 * (tc + m.dead_time_s))
    if m.kind == "sopdt":
        return Tuning("simc", "pid", "series", kc, ti, m.tau2_s, "SIMC PID (series form)", {"tau_c_s": tc})
    return Tuning("simc", "pi", "ideal", kc, ti, 0.0, "SIMC PI", {"tau_c_s": tc})


def lambda_tuning(m: Model, lam: float | None = None) -> Tuning:
    """Lambda (Dahlin) PI for FOPDT: Kc = tau / (k (lambda + theta)), Ti = tau. Default lambda = tau (closed loop
    as fast as the open loop). A SOPDT model is first reduced to FOPDT by the half rule."""
    f = m if m.kind == "fopdt" else half_rule([m.tau1_s, m.tau2_s], m.dead_time_s, m.gain_cm_per_cm3s, 1)
    lam_v = f.tau1_s if lam is None else lam
    if lam_v + f.dead_time_s <= 0:
        raise TuningError("lambda tuning needs lambda + theta > 0")
    kc = f.tau1_s / (f.gain_cm_per_cm3s * (lam_v + f.dead_time_s))
    note = "lambda PI" + ("" if m.kind == "fopdt" else " (on the half-rule FOPDT of the SOPDT model)")
    return Tuning("lambda", "pi", "ideal", kc, f.tau1_s, 0.0, note, {"lambda_s": lam_v, "tau_s": f.tau1_s})


def imc(m: Model, lam: float | None = None) -> Tuning:
    """IMC-PID. FOPDT (Rivera, Morari & Skogestad 1986, first-order Pade of the delay): Kc = (2 tau + theta) /
    (k (2 lambda + theta)), Ti = tau + theta/2, Td = tau theta / (2 tau + theta). SOPDT (delay kept whole):
    Kc = (tau1 + tau2) / (k (lambda + theta)), Ti = tau1 + tau2, Td = tau1 tau2 / (tau1 + tau2). Ideal form.
    Default lambda = max(theta, 0.25 tau1) (Rivera et al.: lambda > 0.8 theta and > 0.1 tau)."""
    lam_v = max(m.dead_time_s, 0.25 * m.tau1_s) if lam is None else lam
    k, th = m.gain_cm_per_cm3s, m.dead_time_s
    if m.kind == "fopdt":
        t = m.tau1_s
        kc = (2 * t + th) / (k * (2 * lam_v + th))
        return Tuning(
            "imc", "pid", "ideal", kc, t + th / 2, t * th / (2 * t + th), "IMC-PID (FOPDT, Pade)", {"lambda_s": lam_v}
        )
    t1, t2 = m.tau1_s, m.tau2_s
    kc = (t1 + t2) / (k * (lam_v + th))
    return Tuning("imc", "pid", "ideal", kc, t1 + t2, t1 * t2 / (t1 + t2), "IMC-PID (SOPDT)", {"lambda_s": lam_v})


def ziegler_nichols(ku: float, tu: float, kind: str = "pid") -> Tuning:
    """Ziegler & Nichols (1942), ultimate-cycle rule: PI Kc = 0.45 Ku, Ti = Tu/1.2; PID Kc = 0.6 Ku, Ti = Tu/2,
    Td = Tu/8 (ideal form)."""
    p = {"ku": ku, "tu_s": tu}
    if kind == "pi":
        return Tuning("zn", "pi", "ideal", 0.45 * ku, tu / 1.2, 0.0, "Ziegler-Nichols PI", p)
    return Tuning("zn", "pid", "ideal", 0.6 * ku, tu / 2.0, tu / 8.0, "Ziegler-Nichols PID", p)


def tyreus_luyben(ku: float, tu: float, kind: str = "pid") -> Tuning:
    """Tyreus & Luyben (1992): PI Kc = Ku/3.2, Ti = 2.2 Tu; PID Kc = Ku/2.2, Ti = 2.2 Tu, Td = Tu/6.3 (ideal)."""
    p = {"ku": ku, "tu_s": tu}
    if kind == "pi":
        return Tuning("tl", "pi", "ideal", ku / 3.2, 2.2 * tu, 0.0, "Tyreus-Luyben PI", p)
    return Tuning("tl", "pid", "ideal", ku / 2.2, 2.2 * tu, tu / 6.3, "Tyreus-Luyben PID", p)


def cohen_coon(m: Model, kind: str = "pid") -> Tuning:
    """Cohen & Coon (1953) for FOPDT (a SOPDT model is reduced by the half rule), r = theta/tau:
    PI  Kc = (tau/(k theta)) (0.9 + r/12),    Ti = theta (30 + 3 r) / (9 + 20 r)
    PID Kc = (tau/(k theta)) (4/3 + r/4),     Ti = theta (32 + 6 r) / (13 + 8 r),   Td = 4 theta / (11 + 2 r)."""
    f = m if m.kind == "fopdt" else half_rule([m.tau1_s, m.tau2_s], m.dead_time_s, m.gain_cm_per_cm3s, 1)
    k, t, th = f.gain_cm_per_cm3s, f.tau1_s, f.dead_time_s
    if th <= 0:
        raise TuningError("Cohen-Coon needs a dead time > 0")
    r = th / t
    base = t / (k * th)
    if kind == "pi":
        return Tuning(
            "cc", "pi", "ideal", base * (0.9 + r / 12), th * (30 + 3 * r) / (9 + 20 * r), 0.0, "Cohen-Coon PI"
        )
    return Tuning(
        "cc",
        "pid",
        "ideal",
        base * (4.0 / 3.0 + r / 4),
        th * (32 + 6 * r) / (13 + 8 * r),
        4 * th / (11 + 2 * r),
        "Cohen-Coon PID",
    )


def tune(
    m: Model,
    rule: str,
    tau_c: float | None = None,
    kind: str = "pid",
    ku: float | None = None,
    tu: float | None = None,
    freq: Any = None,
) -> Tuning:
    """Applies rule to model m. tau_c: SIMC's tau_c, or lambda for lambda/IMC. zn/tl use Ku/Tu when both are given,
    else the ultimate point of freq (a frequency response function, default the model's own)."""
    if rule == "simc":
        return simc(m, tau_c)
    if rule == "lambda":
        return lambda_tuning(m, tau_c)
    if rule == "imc":
        return imc(m, tau_c)
    if rule == "cc":
        return cohen_coon(m, kind)
    if rule in ("zn", "tl"):
        if (ku is None) != (tu is None):
            raise TuningError("give both --ku and --tu, or neither (then the model's ultimate point is used)")
        if ku is None or tu is None:
            ku, tu = ultimate_point(freq or m.frequency_response)
        return ziegler_nichols(ku, tu, kind) if rule == "zn" else tyreus_luyben(ku, tu, kind)
    raise TuningError(f"rule {rule!r}: allowed: {', '.join(RULES)}")


# ---- controller configuration ------------------------------------------------------------------------------


def controller_keys(t: Tuning, b: float = 1.0, c: float = 0.0, deriv: str = "on_measurement") -> dict[str, str]:
    """The controller keys (docs/config-controller.md) of a tuning: parallel gains, setpoint weights, derivative."""
    if not 0 <= b <= 1 or not 0 <= c <= 1:
        raise TuningError(f"b = {b:g}, c = {c:g}: setpoint weights must be in [0, 1]")
    if deriv not in DERIVS:
        raise TuningError(f"deriv {deriv!r}: allowed: {', '.join(DERIVS)}")
    kp, ki, kd = t.parallel
    if not all(math.isfinite(x) and x >= 0 for x in (kp, ki, kd)):
        raise TuningError(f"{t.note}: gains Kp = {kp:g}, Ki = {ki:g}, Kd = {kd:g} are not all finite and >= 0")
    return {
        "control.algorithm": "pid",
        "pid.kp": f"{kp:.6g}",
        "pid.ki": f"{ki:.6g}",
        "pid.kd": f"{kd:.6g}",
        "pid.b": f"{b:g}",
        "pid.c": f"{c:g}",
        "pid.deriv": deriv,
    }


def config_text(keys: dict[str, str], header: list[str]) -> str:
    """The INI text for tank-controller --config (and hil loop --controller)."""
    sections: dict[str, list[str]] = {}
    for k, v in keys.items():
        sec, name = k.split(".", 1)
        sections.setdefault(sec, []).append(f"{name} = {v}")
    lines = [f"; {h}" for h in header]
    for sec, rows in sections.items():
        lines += ["", f"[{sec}]", *rows]
    return "\n".join(lines) + "\n"


def write_config(path: Path, keys: dict[str, str], header: list[str]) -> None:
    """config_text into path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(config_text(keys, header))


def read_config(path: Path) -> dict[str, str]:
    """SECTION.KEY -> value of a tank-controller INI file (comments ';' or '#')."""
    cp = configparser.ConfigParser(inline_comment_prefixes=(";", "#"), interpolation=None)
    try:
        with path.open() as f:
            cp.read_file(f)
    except (OSError, configparser.Error) as exc:
        raise TuningError(f"{path}: cannot read the controller configuration: {exc}") from None
    return {f"{s}.{k}": v.strip() for s in cp.sections() for k, v in cp.items(s)}


def toml_set_line(keys: dict[str, str]) -> str:
    """The same keys as a scenario's ``[controller] set = {...}`` inline table."""
    cells = []
    for k, v in keys.items():
        try:
            float(v)
            cells.append(f'"{k}" = {v}')
        except ValueError:
            cells.append(f'"{k}" = "{v}"')
    return "set = { " + ", ".join(cells) + " }"


def describe(t: Tuning) -> str:
    kp, ki, kd = t.parallel
    own = f"Kc = {t.kc:.5g}, Ti = {t.ti_s:.5g} s" + (f", Td = {t.td_s:.5g} s" if t.type == "pid" else "")
    extra = ", ".join(f"{k} = {v:.5g}" for k, v in t.params.items())
    return (
        f"{t.note} ({t.form} form: {own}{'; ' + extra if extra else ''}) -> Kp = {kp:.5g}, Ki = {ki:.5g}, Kd = {kd:.5g}"
    )
