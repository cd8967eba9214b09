"""A second, independent implementation of the E2E CRC for the tests (Python, bitwise)."""
from __future__ import annotations


def crc8_j1850(data: bytes, crc: int = 0xFF) -> int:
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def payload_crc(data_id: int, payload: bytes) -> int:
    """Profile 11 CRC: over data ID (low, high) and payload[1:], xor-out 0xFF."""
    return crc8_j1850(bytes([data_id & 0xFF, data_id >> 8]) + payload[1:]) ^ 0xFF
