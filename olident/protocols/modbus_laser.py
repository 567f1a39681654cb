"""The RS485 laser's Modbus registers: where the distance is, how it is scaled and what says out of range, as a LaserProfile; and the distance to and from those registers. The register map is a stand-in to be checked on the real sensor (docs/hardware.md §2): every one of its choices is a field of LaserProfile."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LaserProfile:
    port: str
    slave: int = 1
    baudrate: int = 9600
    function: int = 3            # 3 holding or 4 input registers
    register: int = 0x0000
    count: int = 2               # 1 (int16) or 2 (int32) registers
    signed: bool = True
    high_word_first: bool = True
    scale_mm: float = 0.01       # mm per count
    sentinel: int | None = 0x7FFFFFFF   # raw value meaning "out of range"
    timeout_s: float = 0.05
    rate_hz: float = 100.0


def decode_registers(regs: list[int], p: LaserProfile) -> float | None:
    """Distance in mm from the raw registers, or None for the out-of-range sentinel."""
    if p.count == 1:
        raw = regs[0]
        bits = 16
    else:
        hi, lo = (regs[0], regs[1]) if p.high_word_first else (regs[1], regs[0])
        raw = (hi << 16) | lo
        bits = 32
    if p.sentinel is not None and raw == (p.sentinel & ((1 << bits) - 1)):
        return None
    if p.signed and raw >= 1 << (bits - 1):
        raw -= 1 << bits
    return raw * p.scale_mm


def encode_distance(mm: float | None, p: LaserProfile) -> list[int]:
    """Registers a sensor would hold for ``mm`` (None: the sentinel); for the simulated sensor."""
    bits = 16 * p.count
    raw = (p.sentinel if mm is None else int(round(mm / p.scale_mm))) & ((1 << bits) - 1)
    if p.count == 1:
        return [raw]
    hi, lo = raw >> 16, raw & 0xFFFF
    return [hi, lo] if p.high_word_first else [lo, hi]
