"""The tests' own E2E reference (profile P11 of docs/protocol.md), written independently of the C code, bitwise.

Byte 0 of a protected frame is a CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over the 16-bit data ID
(the CAN ID, low byte first) and bytes 1..DLC-1. Every Python test that checks or makes a CRC uses this module.
"""

from __future__ import annotations

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF


def crc8_j1850(data: bytes, crc: int = INIT) -> int:
    """The CRC register after data, without the final xor-out (so that it can be continued)."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def payload_crc(data_id: int, payload: bytes | bytearray) -> int:
    """The byte 0 a frame with this data ID and payload (byte 0 ignored) must carry."""
    return crc8_j1850(bytes([data_id & 0xFF, data_id >> 8]) + bytes(payload[1:])) ^ XOR_OUT


def protect(data_id: int, payload: bytes | bytearray) -> bytes:
    """payload with its CRC written into byte 0."""
    return bytes([payload_crc(data_id, payload)]) + bytes(payload[1:])


def e2e_ok(data_id: int, data: bytes | bytearray) -> bool:
    return data[0] == payload_crc(data_id, data)
