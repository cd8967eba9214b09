"""Defaults and allowed values of the two processes' configuration keys, read from their generated key tables.

docs/config-plant.md and docs/config-controller.md are printed by ``tank-plant --help-config`` and
``tank-controller --help-config`` from the C schemas (plant_emulator/plant_config.c, controller/controller_config.c),
and a unit test keeps each file equal to its binary's output; so they are the C defaults in a form that exists
without a build. Tank limits, the pump limit and the enum choices the scenarios allow come from here.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DOCS = {"plant": REPO / "docs" / "config-plant.md", "controller": REPO / "docs" / "config-controller.md"}

_SECTION = re.compile(r"^## \[([a-z0-9_]+)\]\s*$")
# | `key` | type | `default` | allowed | unit | run-time | description |
_ROW = re.compile(r"^\| `([a-z0-9_]+)` \| ([a-z]+) \| `([^`]*)` \| ([^|]*) \| ([^|]*) \| (yes|no) \| ")


class ConfigDocError(RuntimeError):
    """A key table that cannot be read (missing file, changed format, unknown key); the message says which."""


@dataclass(frozen=True)
class Key:
    """One row of a key table."""

    name: str  # SECTION.KEY
    type: str  # double, int, bool, enum, string, ...
    default: str  # as the table prints it
    allowed: str  # e.g. "1 .. 50" or "pid, fuzzy"
    unit: str
    runtime: bool


@functools.cache
def keys(process: str) -> dict[str, Key]:
    """SECTION.KEY -> Key of process 'plant' or 'controller', in table order."""
    if process not in DOCS:
        raise ValueError(f"process '{process}' is not allowed; allowed: {', '.join(DOCS)}")
    path = DOCS[process]
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ConfigDocError(f"{path}: cannot read the {process}'s key table: {exc.strerror}") from exc
    out: dict[str, Key] = {}
    section = None
    for line in lines:
        m = _SECTION.match(line)
        if m:
            section = m.group(1)
            continue
        m = _ROW.match(line)
        if m and section is not None:
            name = f"{section}.{m.group(1)}"
            out[name] = Key(name, m.group(2), m.group(3), m.group(4).strip(), m.group(5).strip(), m.group(6) == "yes")
    if not out:
        raise ConfigDocError(f"{path}: no key rows found (has the format of --help-config changed?)")
    return out


def key(process: str, name: str) -> Key:
    table = keys(process)
    if name not in table:
        raise ConfigDocError(f"{DOCS[process]}: no key '{name}' (the scripts need it)")
    return table[name]


def default_number(process: str, name: str) -> float:
    """The default of a numeric key, e.g. default_number('plant', 'model.rim1') == 30.0."""
    k = key(process, name)
    if k.type not in ("double", "int"):
        raise ConfigDocError(f"{DOCS[process]}: key '{name}' is of type {k.type}, not a number")
    return float(k.default)


def choices(process: str, name: str) -> tuple[str, ...]:
    """The values of an enum key, in the schema's order (which is also their numeric order on the wire)."""
    k = key(process, name)
    if k.type != "enum":
        raise ConfigDocError(f"{DOCS[process]}: key '{name}' is of type {k.type}, not an enum")
    return tuple(v.strip() for v in k.allowed.split(","))
