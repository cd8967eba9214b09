"""Study files for ``hil sweep``: parameters as grids or distributions, sampled into a list of runs.

A study file (TOML, format in docs/studies.md) names a base scenario and the parameters to vary: plant keys
(``plant.SECTION.KEY``), controller keys (``controller.SECTION.KEY``), scenario fields (``scenario.PATH``, a
path into the scenario file, e.g. ``scenario.timeline[1].qd2``) and two derived ones, ``plant.pump_gain`` and
``scenario.operating_point_cm``. Each is a fixed value, a grid, or a distribution (uniform, normal, log-normal,
choice), sampled with scipy.stats.qmc (Latin hypercube, or Sobol in powers of two) from the study's seed.
``[variants.NAME]`` tables bundle fixed settings (e.g. one table per controller); the parameter ``variant``
chooses among them (by default every variant, as a grid).

The runs are the grid's combinations crossed with the samples: every combination sees the same sampled points
(common random numbers, so variants are compared on the same plants). Each run is the base scenario's TOML
with the run's values written into it and parsed again by hiltools.scenario, so every value is checked as a
scenario file's would be. A run's key is the hash of that scenario (and of SIL/HIL): the same parameters give the
same key, which is what makes a study resumable.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats  # type: ignore[import-untyped]
from scipy.stats import qmc  # type: ignore[import-untyped]

from . import config_doc, scenario

DISTRIBUTIONS = ("uniform", "normal", "lognormal", "choice", "grid")
SAMPLERS = ("lhs", "sobol")
PUMP_GAIN = "plant.pump_gain"
OPERATING_POINT = "scenario.operating_point_cm"
# Plant and controller keys the scenario file holds as fields of its own (the runner passes them as options).
_SCENARIO_FIELDS = {
    "plant.model.type": ("plant", "model"),
    "plant.model.h1_init": ("plant", "h1_init_cm"),
    "plant.model.h2_init": ("plant", "h2_init_cm"),
    "plant.model.qp_init": ("plant", "qp_init_cm3s"),
    "plant.run.seed": ("plant", "seed"),
    "controller.control.algorithm": ("controller", "algorithm"),
    "controller.setpoint.h2": ("controller", "setpoint_cm"),
}
# Keys a study cannot vary: the run's time base and I/O belong to the runner.
_RUNNER_SECTIONS = ("time", "can", "lcm")
# Plant flows scaled by 1/gain to emulate a pump gain (tank-plant has no such key; docs/studies.md).
_FLOW_KEYS = ("model.area1", "model.area2", "model.a1", "model.a2", "model.a3", "disturbance.qd1", "disturbance.qd2")
_TIMELINE_FLOWS = ("qd1", "qd2", "a1", "a2", "a3")
_PATH_PART = re.compile(r"^([a-z_][a-z0-9_]*)(?:\[(\d+)\])?$")
# Wall-clock wait for the plant in a lockstep HIL run of a study (the default 0.2 s lets load change a run).
HIL_LOCKSTEP_TIMEOUT_S = 10.0
TOP_FIELDS = ("name", "description", "scenario", "seed", "sampling", "parameters", "variants", "report")


class StudyError(ValueError):
    """A study file that cannot be used; the message names the file, the field and what is allowed."""


@dataclass(frozen=True)
class Param:
    """One varied (or fixed) parameter of a study."""

    name: str
    kind: str  # fixed, grid, uniform, normal, lognormal, choice
    values: tuple[Any, ...] = ()  # fixed: (value,); grid/choice: the values
    weights: tuple[float, ...] = ()  # choice
    dist: Any = None  # scipy.stats frozen distribution (uniform, normal, lognormal)

    @property
    def sampled(self) -> bool:
        return self.kind in ("uniform", "normal", "lognormal", "choice")


@dataclass(frozen=True)
class Study:
    name: str
    path: Path
    description: str
    base: Path  # the base scenario file
    base_data: dict[str, Any]
    seed: int
    sampler: str  # lhs, sobol or grid (no sampled parameter)
    samples: int  # sampled points per grid combination (1 without sampled parameters)
    params: tuple[Param, ...]
    variants: dict[str, dict[str, Any]]
    report_metrics: tuple[str, ...] = ()
    group_by: tuple[str, ...] = ()  # the grid parameters (summary and plots per combination)
    text_sha256: str = ""

    @property
    def grid(self) -> tuple[Param, ...]:
        return tuple(p for p in self.params if p.kind == "grid")

    @property
    def sampled(self) -> tuple[Param, ...]:
        return tuple(p for p in self.params if p.sampled)


@dataclass(frozen=True)
class Run:
    index: int
    key: str
    params: dict[str, Any]  # parameter -> value (the table's columns)
    scenario: scenario.Scenario
    scenario_text: str  # the run's scenario file (TOML)
    pump_gain: float = 1.0


@dataclass
class Plan:
    study: Study
    runs: list[Run] = field(default_factory=list)


# ---- reading a study file -------------------------------------------------------------------------------------


def _fail(path: Path, where: str, problem: str) -> StudyError:
    return StudyError(f"{path}: {where}: {problem}")


def _number(path: Path, where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _fail(path, where, f"must be a finite number (got {v!r})")
    return float(v)


def _keys_of(process: str) -> dict[str, config_doc.Key]:
    try:
        return config_doc.keys(process)
    except config_doc.ConfigDocError as exc:
        raise StudyError(str(exc)) from exc


def check_name(path: Path, name: str) -> None:
    """A parameter name the study can apply, or StudyError saying what names are allowed."""
    where = f'parameters."{name}"'
    if name in ("variant", PUMP_GAIN, OPERATING_POINT):
        return
    head, _, rest = name.partition(".")
    if head in ("plant", "controller"):
        table = _keys_of(head)
        if rest not in table:
            close = difflib.get_close_matches(rest, list(table), n=3, cutoff=0.6)
            hint = f" (did you mean {', '.join(head + '.' + c for c in close)}?)" if close else ""
            raise _fail(
                path,
                where,
                f"{rest!r} is not a {head} key{hint}; keys: docs/config-{head}.md (or tank-{head} --help-config)",
            )
        if rest.split(".")[0] in _RUNNER_SECTIONS:
            raise _fail(path, where, f"[{rest.split('.')[0]}] keys belong to the runner and cannot be varied")
        return
    if head == "scenario" and rest:
        for part in rest.split("."):
            if not _PATH_PART.match(part):
                raise _fail(path, where, f"{part!r} is not a field name (fields like timeline[1].qd2)")
        return
    raise _fail(
        path,
        where,
        "unknown parameter; allowed: plant.SECTION.KEY, controller.SECTION.KEY, scenario.PATH (a field of the "
        f"scenario file), {PUMP_GAIN}, {OPERATING_POINT}, variant",
    )


def nominal(study_path: Path, base: dict[str, Any], name: str) -> float | None:
    """The value a parameter has in the base scenario (or the process's default), for relative distributions."""
    if name == PUMP_GAIN:
        return 1.0
    if name == OPERATING_POINT:
        v = base.get("controller", {}).get("setpoint_cm", 9.0)
        return float(v)
    if name in _SCENARIO_FIELDS:
        sec, fld = _SCENARIO_FIELDS[name]
        if fld in base.get(sec, {}):
            v = base[sec][fld]
            return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    head, _, rest = name.partition(".")
    if head in ("plant", "controller"):
        sets = base.get(head, {}).get("set", {})
        v = sets.get(rest)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return float(v)
        try:
            return config_doc.default_number(head, rest)
        except config_doc.ConfigDocError:
            return None
    if head == "scenario":
        try:
            v = _get_path(base, rest)
        except KeyError:
            return None
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    return None


_SPEC_FIELDS = {
    "uniform": ("low", "high", "rel"),
    "normal": ("mean", "std", "rel_std", "low", "high"),
    "lognormal": ("median", "sigma"),
    "choice": ("values", "weights"),
    "grid": ("values", "start", "stop", "num", "step"),
}


def parse_param(path: Path, name: str, spec: Any, base: dict[str, Any]) -> Param:
    where = f'parameters."{name}"'
    if not isinstance(spec, dict):
        if isinstance(spec, (int, float, str, bool)):
            return Param(name, "fixed", (spec,))
        raise _fail(path, where, f"must be a value or a table with dist = {' | '.join(DISTRIBUTIONS)}")
    if "grid" in spec and "dist" not in spec:  # short form: { grid = [...] }
        spec = {"dist": "grid", "values": spec["grid"], **{k: v for k, v in spec.items() if k != "grid"}}
    kind = spec.get("dist")
    if kind not in DISTRIBUTIONS:
        raise _fail(path, where + ".dist", f"{kind!r} is not allowed; allowed: {', '.join(DISTRIBUTIONS)}")
    allowed = _SPEC_FIELDS[kind]
    for k in spec:
        if k != "dist" and k not in allowed:
            raise _fail(path, f"{where}.{k}", f"unknown field for dist = {kind}; allowed: {', '.join(allowed)}")

    def num(k: str) -> float:
        return _number(path, f"{where}.{k}", spec[k])

    def nom() -> float:
        v = nominal(path, base, name)
        if v is None:
            raise _fail(path, where, "a relative spread needs a numeric nominal value, and this one has none")
        return v

    if kind == "grid":
        if "values" in spec:
            vals = spec["values"]
            if not isinstance(vals, list) or not vals:
                raise _fail(path, where + ".values", "must be a non-empty list")
            return Param(name, "grid", tuple(vals))
        if "start" not in spec or "stop" not in spec or ("num" in spec) == ("step" in spec):
            raise _fail(path, where, "a grid needs values = [...], or start and stop with num or step")
        start, stop = num("start"), num("stop")
        if "num" in spec:
            n = spec["num"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise _fail(path, where + ".num", f"must be an integer >= 1 (got {n!r})")
            vals = [float(x) for x in np.linspace(start, stop, n)]
        else:
            step = num("step")
            if not step > 0 or stop < start:
                raise _fail(path, where, f"needs step > 0 and stop >= start (got {start:g} .. {stop:g} by {step:g})")
            n = int(math.floor((stop - start) / step + 1e-9)) + 1
            vals = [round(start + i * step, 12) for i in range(n)]
        return Param(name, "grid", tuple(vals))
    if kind == "choice":
        vals = spec.get("values")
        if not isinstance(vals, list) or not vals:
            raise _fail(path, where + ".values", "must be a non-empty list")
        w = spec.get("weights", [1.0] * len(vals))
        if not isinstance(w, list) or len(w) != len(vals):
            raise _fail(path, where + ".weights", f"must be a list of {len(vals)} numbers (one per value)")
        ws = [_number(path, where + ".weights", x) for x in w]
        if any(x < 0 for x in ws) or not sum(ws) > 0:
            raise _fail(path, where + ".weights", f"must be >= 0 with a positive sum (got {w!r})")
        return Param(name, "choice", tuple(vals), tuple(x / sum(ws) for x in ws))
    if kind == "uniform":
        if "rel" in spec:
            if "low" in spec or "high" in spec:
                raise _fail(path, where, "give either rel or low and high, not both")
            rel = num("rel")
            if not 0 < rel < 1:
                raise _fail(path, where + ".rel", f"must be in (0, 1): nominal * (1 +- rel) (got {rel:g})")
            c = nom()
            lo, hi = c * (1 - rel), c * (1 + rel)
        else:
            if "low" not in spec or "high" not in spec:
                raise _fail(path, where, "uniform needs low and high (or rel, a spread around the nominal value)")
            lo, hi = num("low"), num("high")
        if not hi > lo:
            raise _fail(path, where, f"needs high > low (got low = {lo:g}, high = {hi:g})")
        return Param(name, "uniform", dist=stats.uniform(loc=lo, scale=hi - lo))
    if kind == "normal":
        mean = num("mean") if "mean" in spec else nom()
        if ("std" in spec) == ("rel_std" in spec):
            raise _fail(path, where, "normal needs std or rel_std (a fraction of the mean), one of them")
        std = num("std") if "std" in spec else num("rel_std") * abs(mean)
        if not std > 0:
            raise _fail(path, where, f"needs a standard deviation > 0 (got {std:g})")
        lo = num("low") if "low" in spec else -math.inf
        hi = num("high") if "high" in spec else math.inf
        if not hi > lo:
            raise _fail(path, where, f"needs high > low (got low = {lo:g}, high = {hi:g})")
        if math.isinf(lo) and math.isinf(hi):
            return Param(name, "normal", dist=stats.norm(loc=mean, scale=std))
        return Param(name, "normal", dist=stats.truncnorm((lo - mean) / std, (hi - mean) / std, loc=mean, scale=std))
    # lognormal: median (default: the nominal value) and sigma, the standard deviation of ln(x)
    median = num("median") if "median" in spec else nom()
    if "sigma" not in spec:
        raise _fail(path, where, "lognormal needs sigma (the standard deviation of ln x); median defaults to nominal")
    sigma = num("sigma")
    if not median > 0 or not sigma > 0:
        raise _fail(path, where, f"needs median > 0 and sigma > 0 (got median = {median:g}, sigma = {sigma:g})")
    return Param(name, "lognormal", dist=stats.lognorm(s=sigma, scale=median))


def _check_value(path: Path, name: str, value: Any) -> None:
    """A value against the key's own range or choices (where the key table gives them)."""
    head, _, rest = name.partition(".")
    if head not in ("plant", "controller") or name in _SCENARIO_FIELDS or name == PUMP_GAIN:
        if name == PUMP_GAIN and not (isinstance(value, (int, float)) and value > 0):
            raise _fail(path, f'parameters."{name}"', f"the pump gain must be a number > 0 (got {value!r})")
        return
    k = _keys_of(head)[rest]
    where = f'parameters."{name}"'
    if k.type in ("double", "int"):
        if isinstance(value, str) and k.auto_word is not None and value == k.auto_word:
            return
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(path, where, f"{value!r} is not a number; allowed: {k.allowed}")
        if (k.minimum is not None and value < k.minimum) or (k.maximum is not None and value > k.maximum):
            raise _fail(path, where, f"value {value!r} is outside the key's range {k.allowed}; narrow the distribution")
    elif k.type == "enum" and k.choices is not None and str(value) not in k.choices:
        raise _fail(path, where, f"{value!r} is not allowed; allowed: {', '.join(k.choices)}")


def load(path: Path) -> Study:
    try:
        text = path.read_bytes()
        data = tomllib.loads(text.decode())
    except OSError as exc:
        raise StudyError(f"{path}: cannot read: {exc.strerror}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: not valid TOML: {exc}") from exc
    return parse(data, path, hashlib.sha256(text).hexdigest())


def _resolve_base(path: Path, name: Any) -> Path:
    if not isinstance(name, str) or not name:
        raise _fail(path, "scenario", "missing: the base scenario (a name in scenarios/ or a path)")
    rel = (path.parent / name).resolve()
    if name.endswith(".toml") and rel.is_file():
        return rel
    try:
        return scenario.resolve(name).resolve()
    except scenario.ScenarioError as exc:
        raise _fail(path, "scenario", str(exc)) from exc


def parse(data: dict[str, Any], path: Path, text_sha256: str = "") -> Study:
    for k in data:
        if k not in TOP_FIELDS:
            raise _fail(path, k, f"unknown field; allowed: {', '.join(TOP_FIELDS)}")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not re.match(r"^[A-Za-z0-9_.-]+$", name):
        raise _fail(path, "name", f"must be a word of letters, digits, _ . - (got {name!r})")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail(path, "description", "must be a string")
    base_path = _resolve_base(path, data.get("scenario"))
    try:
        base_data = tomllib.loads(base_path.read_text())
        scenario.parse(copy.deepcopy(base_data), base_path)
    except (OSError, tomllib.TOMLDecodeError, scenario.ScenarioError) as exc:
        raise _fail(path, "scenario", f"the base scenario cannot be used: {exc}") from exc
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(path, "seed", f"must be an integer >= 0 (got {seed!r})")

    variants_raw = data.get("variants", {})
    if not isinstance(variants_raw, dict):
        raise _fail(path, "variants", "must be a table of tables ([variants.NAME] with parameter = value lines)")
    variants: dict[str, dict[str, Any]] = {}
    for vname, vtable in variants_raw.items():
        if not isinstance(vtable, dict):
            raise _fail(path, f"variants.{vname}", "must be a table of parameter = value")
        for pname, value in vtable.items():
            check_name(path, pname)
            if pname == "variant" or isinstance(value, (dict, list)):
                raise _fail(path, f'variants.{vname}."{pname}"', "a variant holds fixed values only")
            _check_value(path, pname, value)
        variants[vname] = dict(vtable)

    raw = data.get("parameters", {})
    if not isinstance(raw, dict):
        raise _fail(path, "parameters", 'must be a table: "NAME" = value or { dist = ... }')
    params: list[Param] = []
    for pname, spec in raw.items():
        check_name(path, pname)
        p = parse_param(path, pname, spec, base_data)
        if pname == "variant":
            if not variants:
                raise _fail(path, 'parameters."variant"', "there are no [variants.NAME] tables to choose from")
            if p.kind not in ("grid", "choice", "fixed"):
                raise _fail(path, 'parameters."variant"', "must be a variant name, a grid or a choice of names")
            for v in p.values:
                if v not in variants:
                    raise _fail(
                        path, 'parameters."variant"', f"{v!r} is not a variant; variants: {', '.join(variants)}"
                    )
        elif p.kind in ("fixed", "grid", "choice"):
            for v in p.values:
                _check_value(path, pname, v)
        params.append(p)
    if variants and not any(p.name == "variant" for p in params):
        params.insert(0, Param("variant", "grid", tuple(variants)))

    sampling = data.get("sampling", {})
    if not isinstance(sampling, dict):
        raise _fail(path, "sampling", "must be a table (method, runs)")
    for k in sampling:
        if k not in ("method", "runs"):
            raise _fail(path, f"sampling.{k}", "unknown field; allowed: method, runs")
    has_sampled = any(p.sampled for p in params)
    method = sampling.get("method", "lhs" if has_sampled else "grid")
    if method not in SAMPLERS + ("grid",):
        raise _fail(path, "sampling.method", f"{method!r} is not allowed; allowed: lhs, sobol, grid")
    runs = sampling.get("runs")
    if has_sampled:
        if method == "grid":
            names = ", ".join(p.name for p in params if p.sampled)
            raise _fail(path, "sampling.method", f"grid cannot sample distributions ({names}); use lhs or sobol")
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise _fail(
                path, "sampling.runs", f"must be an integer >= 1: points sampled per grid combination (got {runs!r})"
            )
        if method == "sobol" and runs & (runs - 1) != 0:
            lo = 1 << (runs.bit_length() - 1)
            raise _fail(
                path,
                "sampling.runs",
                f"Sobol points come in powers of two (their balance is lost otherwise): {runs} is not one; "
                f'use {lo} or {lo * 2}, or method = "lhs"',
            )
        samples = runs
    else:
        if runs not in (None, 1):
            raise _fail(path, "sampling.runs", "without distributions the runs are the grid's combinations; drop runs")
        samples = 1
        method = "grid"

    report = data.get("report", {})
    if not isinstance(report, dict):
        raise _fail(path, "report", "must be a table (metrics = [...])")
    for k in report:
        if k not in ("metrics", "group_by"):
            raise _fail(path, f"report.{k}", "unknown field; allowed: metrics, group_by")
    grid_names = [p.name for p in params if p.kind == "grid"]
    group_by = report.get("group_by", grid_names)
    if not isinstance(group_by, list) or any(g not in grid_names for g in group_by):
        raise _fail(
            path, "report.group_by", f"must be a list of grid parameters (here: {', '.join(grid_names) or 'none'})"
        )
    metrics = report.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _fail(path, "report.metrics", "must be a list of table column names, e.g. step1_overshoot_pct")
    return Study(
        name=name,
        path=path,
        description=description,
        base=base_path,
        base_data=base_data,
        seed=seed,
        sampler=method,
        samples=samples,
        params=tuple(params),
        variants=variants,
        report_metrics=tuple(metrics),
        group_by=tuple(group_by),
        text_sha256=text_sha256,
    )


# ---- sampling -------------------------------------------------------------------------------------------------


def unit_points(study: Study) -> np.ndarray:
    """samples x d points in [0, 1)^d for the sampled parameters (d = 0: one empty point)."""
    d = len(study.sampled)
    if d == 0:
        return np.zeros((study.samples, 0))
    if study.sampler == "sobol":
        return np.asarray(qmc.Sobol(d, scramble=True, rng=study.seed).random_base2(int(math.log2(study.samples))))
    return np.asarray(qmc.LatinHypercube(d, rng=study.seed).random(study.samples))


def _to_value(p: Param, u: float) -> Any:
    if p.kind == "choice":
        edges = np.cumsum(p.weights)
        i = int(np.searchsorted(edges, u, side="right"))
        return p.values[min(i, len(p.values) - 1)]
    return float(p.dist.ppf(u))


def points(study: Study) -> list[dict[str, Any]]:
    """The sampled values of every point, in order."""
    u = unit_points(study)
    out = []
    for row in u:
        out.append({p.name: _to_value(p, float(x)) for p, x in zip(study.sampled, row, strict=True)})
    return out


# ---- applying parameters to the scenario ----------------------------------------------------------------------


def _split(path_text: str) -> list[str | int]:
    parts: list[str | int] = []
    for part in path_text.split("."):
        m = _PATH_PART.match(part)
        assert m is not None
        parts.append(m.group(1))
        if m.group(2) is not None:
            parts.append(int(m.group(2)))
    return parts


def _get_path(data: dict[str, Any], path_text: str) -> Any:
    node: Any = data
    for part in _split(path_text):
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            raise KeyError(path_text) from None
    return node


def _set_path(data: dict[str, Any], path_text: str, value: Any) -> None:
    parts = _split(path_text)
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise KeyError(f"{path_text}: no entry [{part}] (the base scenario has {len(node)} there)")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise KeyError(f"{path_text}: {part} is not inside a table")
            node = node.setdefault(part, [] if isinstance(parts[i + 1], int) else {})
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise KeyError(f"{path_text}: no entry [{last}]")
    elif not isinstance(node, dict):
        raise KeyError(f"{path_text}: {last} is not inside a table")
    node[last] = value


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def apply(base: dict[str, Any], values: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """The base scenario's data with the run's values in; also the pump gain (1 when not varied)."""
    data = copy.deepcopy(base)
    gain = 1.0
    op: float | None = None
    for name, raw in values.items():
        value = _plain(raw)
        if name == "variant":
            continue
        if name == PUMP_GAIN:
            gain = float(value)
        elif name == OPERATING_POINT:
            op = float(value)
        elif name in _SCENARIO_FIELDS:
            sec, fld = _SCENARIO_FIELDS[name]
            data.setdefault(sec, {})[fld] = value
        elif name.startswith("scenario."):
            _set_path(data, name.removeprefix("scenario."), value)
        else:
            head, _, rest = name.partition(".")
            data.setdefault(head, {}).setdefault("set", {})[rest] = value
    plant = data.setdefault("plant", {})
    sets = plant.setdefault("set", {})
    if gain != 1.0:
        # A pump delivering gain x its command is, for the levels, the same as a plant whose areas, outlet
        # coefficients and disturbance flows are all divided by the gain (divide eq. (6)/(7) by it).
        for k in _FLOW_KEYS:
            sets[k] = float(sets.get(k, config_doc.default_number("plant", k))) / gain
        for entry in data.get("timeline", []):
            for k in _TIMELINE_FLOWS:
                if k in entry:
                    entry[k] = float(entry[k]) / gain
    if op is not None:
        if plant.get("model", "nonlinear") != "nonlinear":
            raise StudyError(f"{OPERATING_POINT}: the steady state is computed for the nonlinear plant only")
        a = {
            k: float(sets.get(f"model.{k}", config_doc.default_number("plant", f"model.{k}")))
            for k in ("a1", "a2", "a3")
        }
        h1 = op * (1.0 + (a["a2"] / a["a3"]) ** 2)
        shift = op - float(data.get("controller", {}).get("setpoint_cm", 9.0))
        plant["h2_init_cm"] = op
        plant["h1_init_cm"] = round(h1, 9)
        plant["qp_init_cm3s"] = round(a["a1"] * math.sqrt(h1) + a["a2"] * math.sqrt(op), 9)
        data.setdefault("controller", {})["setpoint_cm"] = op
        for entry in data.get("timeline", []):
            if "setpoint_cm" in entry:
                entry["setpoint_cm"] = round(float(entry["setpoint_cm"]) + shift, 9)
    return data, gain


def toml_text(data: dict[str, Any]) -> str:
    """A scenario's data as TOML (what the run's scenario file holds; stable, so it also keys the run)."""

    lines: list[str] = []
    tables = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif k == "timeline":
            continue
        else:
            lines.append(f"{k} = {scenario.toml_value(v)}")
    for k, v in tables:
        lines += ["", f"[{k}]"] + [f"{kk} = {scenario.toml_value(vv)}" for kk, vv in v.items()]
    for entry in data.get("timeline", []):
        lines += ["", "[[timeline]]"] + [f"{kk} = {scenario.toml_value(vv)}" for kk, vv in entry.items()]
    return "\n".join(lines) + "\n"


def run_key(text: str, hil: bool) -> str:
    return hashlib.sha256((("hil\n" if hil else "sil\n") + text).encode()).hexdigest()[:16]


def plan(study: Study, hil: bool = False) -> Plan:
    """Every run of the study, in the table's order (grid combinations outer, sampled points inner)."""
    grid = study.grid
    fixed = {p.name: p.values[0] for p in study.params if p.kind == "fixed"}
    pts = points(study)
    out = Plan(study)
    combos = list(itertools.product(*(p.values for p in grid))) if grid else [()]
    seen: dict[str, int] = {}
    for combo in combos:
        gvals = dict(zip((p.name for p in grid), combo, strict=True))
        for pt in pts:
            shown: dict[str, Any] = {**fixed, **gvals, **pt}
            values: dict[str, Any] = {}
            variant = shown.get("variant")
            if variant is not None:
                values.update(study.variants[str(variant)])
            values.update(shown)
            where = ", ".join(f"{k} = {_plain(v)!r}" for k, v in shown.items())
            for name, v in pt.items():
                _check_value(study.path, name, _plain(v))
            try:
                data, gain = apply(study.base_data, values)
                if hil:
                    # As the golden and shoot-out runs: a loaded machine must not change a lockstep HIL run.
                    sets = data.setdefault("controller", {}).setdefault("set", {})
                    sets.setdefault("time.lockstep_timeout", HIL_LOCKSTEP_TIMEOUT_S)
                text = toml_text(data)
                sc = scenario.parse(tomllib.loads(text), study.base)
            except (scenario.ScenarioError, KeyError, TypeError, StudyError) as exc:
                raise StudyError(f"{study.path}: run {len(out.runs)} ({where}): {exc}") from exc
            sc = _with_name(sc, f"{study.name}-{len(out.runs)}")
            key = run_key(text, hil)
            if key in seen:
                raise StudyError(
                    f"{study.path}: runs {seen[key]} and {len(out.runs)} are the same run ({where}); "
                    "a grid with repeated values?"
                )
            seen[key] = len(out.runs)
            params = {k: _plain(v) for k, v in shown.items()}
            out.runs.append(Run(len(out.runs), key, params, sc, text, gain))
    return out


def _with_name(sc: scenario.Scenario, name: str) -> scenario.Scenario:
    from dataclasses import replace

    return replace(sc, name=name)
