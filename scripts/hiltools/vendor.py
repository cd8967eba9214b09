"""``hil vendor-map``: our rig signals mapped onto a user's own DBC, as a controller config section.

cantools parses the vendor's DBC (we have no DBC parser of our own); MAP.toml says which message.signal of it
carries each rig signal and, where the units differ, the factor from the DBC's unit to ours. The output is the
``[rig] profile = vendor`` switch and a ``[vendor]`` section with one line per rig signal: CAN ID, DLC, start
bit, length, byte order, signedness, factor and offset in the rig's units, range and cycle time, which the
controller's runtime codec (protocol/signal_codec.h) checks at load. docs/real-rig.md, "A vendor DBC".

MAP.toml::

    [h1]                          # level of tank 1, cm
    signal = "LT1_PV.LevelMM"
    scale = 0.1                   # cm per DBC unit (mm); default 1
    [h1_status]                   # optional: the transmitter's diagnosis, value `ok` = healthy
    signal = "LT1_PV.Status"
    ok = 0
    [h2] ... [h2_status] ...
    [flow_cmd]                    # pump flow command, cm^3/s (sent by the controller)
    signal = "DRIVE_SETPOINT.SpeedRef"
    [enable]                      # pump enable, 1 = run (same message as flow_cmd)
    signal = "DRIVE_SETPOINT.RunCmd"
    [flow_fb]                     # pump flow feedback, cm^3/s
    signal = "DRIVE_STATUS.FlowMeas"
    [pump_fault]                  # optional: the drive's fault bit, value `ok` = healthy
    signal = "DRIVE_STATUS.Tripped"
    ok = 0
    [cycle_ms]                    # optional: cycle time of a message the DBC gives none for
    DRIVE_STATUS = 10
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cantools

# Rig signals: (key, required, sent by the controller, has a physical value to scale, what it is)
RIG_SIGNALS: tuple[tuple[str, bool, bool, bool, str], ...] = (
    ("h1", True, False, True, "level of tank 1, cm"),
    ("h2", True, False, True, "level of tank 2 (the controlled level), cm"),
    ("flow_fb", True, False, True, "pump flow feedback, cm^3/s"),
    ("flow_cmd", True, True, True, "pump flow command, cm^3/s"),
    ("enable", True, True, False, "pump enable, 1 = run"),
    ("h1_status", False, False, False, "diagnosis of level transmitter 1 (value `ok` = healthy)"),
    ("h2_status", False, False, False, "diagnosis of level transmitter 2"),
    ("pump_fault", False, False, False, "the drive's fault indication (value `ok` = healthy)"),
)
RIG_KEYS = tuple(k for k, *_ in RIG_SIGNALS)
MAX_BITS = 32  # protocol/signal_codec.h: SIGNAL_CODEC_MAX_BITS


class VendorMapError(ValueError):
    """A mapping that cannot work: the message names the key, the DBC item and what is allowed."""


@dataclass(frozen=True)
class SignalLayout:
    """One rig signal's place in the vendor's frame, in the rig's units (what the C codec reads)."""

    key: str
    message: str
    signal: str
    can_id: int
    dlc: int
    start: int
    length: int
    big_endian: bool
    signed: bool
    factor: float
    offset: float
    minimum: float
    maximum: float
    cycle_ms: int
    ok: int | None  # status signals: the raw value meaning healthy

    def text(self) -> str:
        """The value of the config key, as protocol/signal_codec.c's signal_codec_parse reads it."""
        parts = [
            f"id=0x{self.can_id:03X}",
            f"dlc={self.dlc}",
            f"start={self.start}",
            f"length={self.length}",
            f"order={'big' if self.big_endian else 'little'}",
            f"signed={int(self.signed)}",
            f"factor={self.factor:.12g}",
            f"offset={self.offset:.12g}",
            f"min={self.minimum:.12g}",
            f"max={self.maximum:.12g}",
            f"cycle_ms={self.cycle_ms}",
        ]
        return " ".join(parts)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise VendorMapError(f"{where}: {value!r} is not a number")
    return float(value)


def build(db: Any, mapping: dict[str, Any]) -> list[SignalLayout]:
    """The layouts of every mapped rig signal, checked against the DBC; VendorMapError names what is wrong."""
    unknown = sorted(set(mapping) - set(RIG_KEYS) - {"cycle_ms"})
    if unknown:
        raise VendorMapError(f"unknown rig signal(s) {', '.join(unknown)}; allowed: {', '.join(RIG_KEYS)}, cycle_ms")
    cycles = mapping.get("cycle_ms", {})
    if not isinstance(cycles, dict):
        raise VendorMapError("[cycle_ms] must be a table MESSAGE = milliseconds")
    out: list[SignalLayout] = []
    for key, required, _sent, physical, what in RIG_SIGNALS:
        entry = mapping.get(key)
        if entry is None:
            if required:
                raise VendorMapError(f'[{key}] missing: {what} must be mapped (signal = "MESSAGE.SIGNAL")')
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get("signal"), str) or "." not in entry["signal"]:
            raise VendorMapError(f'[{key}]: needs signal = "MESSAGE.SIGNAL"')
        extra = sorted(set(entry) - {"signal", "scale", "ok"})
        if extra:
            raise VendorMapError(f"[{key}]: unknown key(s) {', '.join(extra)}; allowed: signal, scale, ok")
        msg_name, sig_name = entry["signal"].split(".", 1)
        try:
            msg = db.get_message_by_name(msg_name)
        except KeyError:
            names = ", ".join(m.name for m in db.messages)
            raise VendorMapError(f"[{key}]: no message {msg_name} in the DBC (it has {names})") from None
        try:
            sig = msg.get_signal_by_name(sig_name)
        except KeyError:
            names = ", ".join(s.name for s in msg.signals)
            raise VendorMapError(f"[{key}]: {msg_name} has no signal {sig_name} (it has {names})") from None
        where = f"[{key}] {msg_name}.{sig_name}"
        if msg.is_extended_frame or msg.frame_id > 0x7FF:
            raise VendorMapError(f"{where}: extended (29-bit) ID 0x{msg.frame_id:X}; allowed: 11-bit IDs")
        if msg.is_multiplexed():
            raise VendorMapError(f"{where}: {msg_name} is multiplexed; allowed: messages without multiplexing")
        if msg.length > 8:
            raise VendorMapError(f"{where}: DLC {msg.length}; allowed: classic CAN, 1..8 bytes")
        if sig.length > MAX_BITS:
            raise VendorMapError(f"{where}: {sig.length} bits; allowed: 1..{MAX_BITS}")
        if getattr(sig.conversion, "is_float", False) or sig.is_float:
            raise VendorMapError(f"{where}: IEEE float signal; allowed: integer signals")
        scale = _number(entry.get("scale", 1.0), f"{where}: scale")
        if not physical and scale != 1.0:
            raise VendorMapError(f"{where}: scale applies to levels and flows only")
        if scale == 0.0:
            raise VendorMapError(f"{where}: scale 0; allowed: a non-zero number")
        ok = entry.get("ok")
        if key.endswith("_status") or key == "pump_fault":
            if ok is None or isinstance(ok, bool) or not isinstance(ok, int):
                raise VendorMapError(f"{where}: needs ok = RAW (the value that means healthy)")
        elif ok is not None:
            raise VendorMapError(f"{where}: ok applies to status signals only")
        cycle = cycles.get(msg_name, msg.cycle_time)
        if cycle is None or cycle == 0:
            if key not in ("flow_cmd", "enable"):
                raise VendorMapError(
                    f"{where}: {msg_name} has no GenMsgCycleTime; give it in [cycle_ms] {msg_name} = MS "
                    "(the supervisor's timeouts need it)"
                )
            cycle = 0
        if isinstance(cycle, bool) or not isinstance(cycle, int) or not 0 <= cycle <= 65535:
            raise VendorMapError(f"[cycle_ms] {msg_name} = {cycle!r}; allowed: 0..65535 ms")
        lo = sig.minimum if sig.minimum is not None else 0.0
        hi = sig.maximum if sig.maximum is not None else 0.0
        lo_s, hi_s = sorted((lo * scale, hi * scale))
        out.append(
            SignalLayout(
                key=key,
                message=msg_name,
                signal=sig_name,
                can_id=msg.frame_id,
                dlc=msg.length,
                start=sig.start,
                length=sig.length,
                big_endian=sig.byte_order == "big_endian",
                signed=sig.is_signed,
                factor=float(sig.scale) * scale,
                offset=float(sig.offset) * scale,
                minimum=lo_s,
                maximum=hi_s,
                cycle_ms=int(cycle),
                ok=ok,
            )
        )
    by_key = {s.key: s for s in out}
    if by_key["flow_cmd"].can_id != by_key["enable"].can_id:
        raise VendorMapError(
            f"flow_cmd ({by_key['flow_cmd'].message}) and enable ({by_key['enable'].message}) must be in the same "
            "message: the controller sends one pump command frame per period"
        )
    return out


def config_text(layouts: list[SignalLayout], dbc: Path) -> str:
    """The controller config lines: [rig] profile = vendor and the [vendor] section."""
    lines = [
        f"; written by `scripts/hil vendor-map {dbc.name}`: rig signals on the vendor's frames (docs/real-rig.md)",
        "; no E2E: the vendor's frames have no CRC or alive counter; timeouts and plausibility checks stay on",
        "[rig]",
        "profile = vendor",
        "",
        "[vendor]",
    ]
    for s in layouts:
        lines.append(f"; {s.message}.{s.signal}")
        lines.append(f"{s.key} = {s.text()}")
        if s.ok is not None:
            lines.append(f"{s.key}_ok = {s.ok}")
    return "\n".join(lines) + "\n"


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "vendor-map",
        help="map the rig signals onto a vendor's DBC: a controller config section",
        description="Reads VENDOR.dbc with cantools and MAP.toml (which message.signal carries each rig signal) "
        "and writes the controller config lines of the vendor profile (docs/real-rig.md, A vendor DBC).",
    )
    p.add_argument("dbc", type=Path, metavar="VENDOR.dbc", help="the vendor's DBC file")
    p.add_argument("--map", type=Path, required=True, metavar="MAP.toml", help="rig signal -> MESSAGE.SIGNAL")
    p.add_argument("--out", type=Path, metavar="FILE", help="write the config here (default: stdout)")


def main(args: argparse.Namespace) -> int:
    try:
        db = cantools.database.load_file(str(args.dbc), strict=True)
    except (OSError, cantools.database.errors.Error, ValueError) as exc:
        print(f"hil vendor-map: {args.dbc}: cannot read the DBC: {exc}", file=sys.stderr)
        return 2
    try:
        mapping = tomllib.loads(args.map.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        print(f"hil vendor-map: {args.map}: {exc}", file=sys.stderr)
        return 2
    try:
        layouts = build(db, mapping)
    except VendorMapError as exc:
        print(f"hil vendor-map: {args.map}: {exc}", file=sys.stderr)
        return 2
    text = config_text(layouts, args.dbc)
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text, encoding="utf-8")
        print(f"hil vendor-map: wrote {args.out}", file=sys.stderr)
    return 0
