"""Defaults and allowed values of the two processes' configuration keys, read from their key tables.

The key tables are the C schemas (plant_emulator/plant_config.c, controller/controller_config.c). Each
process prints its table as JSON (``tank-plant --help-config=json``, ``tank-controller --help-config=json``),
and this module reads it from the built executables of the build tree the other tools use ($TANK_BUILD_DIR or
build/, see lcmtypes.default_build_dir). Tank limits, the pump limit and the enum choices the scenarios allow
come from here, so they are the values the processes really use. docs/config-*.md are the Markdown
rendering of the same tables, for people.
"""

from __future__ import annotations

import functools
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import lcmtypes

EXECUTABLES = {"plant": "tank-plant", "controller": "tank-controller"}
_FIELDS = ("section", "key", "type", "unit", "default", "min", "max", "choices", "allowed", "runtime", "help")


class ConfigDocError(RuntimeError):
    """A key table that cannot be read (executable missing or failing, changed format, unknown key)."""


@dataclass(frozen=True)
class Key:
    """One key of a process's table."""

    name: str  # SECTION.KEY
    type: str  # double, int, bool, enum, string
    default: str  # as a config file would hold it
    allowed: str  # what the error messages say, e.g. "1 .. 50 cm" or "pid, fuzzy"
    unit: str
    runtime: bool
    minimum: float | None = None  # double/int: inclusive bound; None when unbounded or not a number
    maximum: float | None = None
    choices: tuple[str, ...] | None = None  # enum: the names, in the schema's (numeric) order
    auto_word: str | None = None  # double: a word accepted instead of a number, e.g. "auto"
    help: str = ""


def executable(process: str, build_dir: Path | None = None) -> Path:
    """The executable that prints the key table of process 'plant' or 'controller'."""
    if process not in EXECUTABLES:
        raise ValueError(f"process '{process}' is not allowed; allowed: {', '.join(EXECUTABLES)}")
    build = build_dir if build_dir is not None else lcmtypes.default_build_dir()
    return build / "bin" / EXECUTABLES[process]


def _bound(value: Any, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigDocError(f"{where}: a bound is neither a number nor null: {value!r}")
    return float(value)


def parse(text: str, where: str) -> dict[str, Key]:
    """SECTION.KEY -> Key from the JSON that --help-config=json prints; where names the source in errors."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigDocError(f"{where}: not the JSON key table (has --help-config=json changed?): {exc}") from exc
    rows = doc.get("keys") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows:
        raise ConfigDocError(f"{where}: no keys found (has the format of --help-config=json changed?)")
    out: dict[str, Key] = {}
    for row in rows:
        if not isinstance(row, dict) or any(field not in row for field in _FIELDS):
            raise ConfigDocError(f"{where}: a key entry lacks one of {', '.join(_FIELDS)}: {row!r}")
        name = f"{row['section']}.{row['key']}"
        choices = row["choices"]
        out[name] = Key(
            name=name,
            type=str(row["type"]),
            default=str(row["default"]),
            allowed=str(row["allowed"]),
            unit=str(row["unit"]),
            runtime=bool(row["runtime"]),
            minimum=_bound(row["min"], where),
            maximum=_bound(row["max"], where),
            choices=tuple(str(c) for c in choices) if isinstance(choices, list) else None,
            auto_word=row.get("auto_word"),
            help=str(row["help"]),
        )
    return out


@functools.cache
def keys(process: str) -> dict[str, Key]:
    """SECTION.KEY -> Key of process 'plant' or 'controller', in table order."""
    exe = executable(process)
    if not exe.exists():
        raise ConfigDocError(
            f"{exe}: not built; the {process}'s key table is read from it. Build it with scripts/setup or "
            f"cmake --build {exe.parent.parent}, or point TANK_BUILD_DIR at a build tree"
        )
    try:
        proc = subprocess.run([str(exe), "--help-config=json"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ConfigDocError(f"{exe} --help-config=json: cannot run: {exc}") from exc
    if proc.returncode != 0:
        raise ConfigDocError(f"{exe} --help-config=json: exit status {proc.returncode}: {proc.stderr.strip()}")
    return parse(proc.stdout, f"{exe} --help-config=json")


def key(process: str, name: str) -> Key:
    table = keys(process)
    if name not in table:
        raise ConfigDocError(f"{executable(process)}: no key '{name}' (the scripts need it)")
    return table[name]


def default_number(process: str, name: str) -> float:
    """The default of a numeric key, e.g. default_number('plant', 'model.rim1') == 30.0."""
    k = key(process, name)
    if k.type not in ("double", "int"):
        raise ConfigDocError(f"{executable(process)}: key '{name}' is of type {k.type}, not a number")
    try:
        return float(k.default)
    except ValueError as exc:
        raise ConfigDocError(f"{executable(process)}: key '{name}' defaults to '{k.default}', not a number") from exc


def choices(process: str, name: str) -> tuple[str, ...]:
    """The values of an enum key, in the schema's order (which is also their numeric order on the wire)."""
    k = key(process, name)
    if k.type != "enum" or k.choices is None:
        raise ConfigDocError(f"{executable(process)}: key '{name}' is of type {k.type}, not an enum")
    return k.choices
