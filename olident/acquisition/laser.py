"""RS485 laser displacement sensors over Modbus RTU (docs/hardware.md §2), with minimalmodbus.

The register map is a **stand-in** (no vendor document for the JORMU BL-200NZ-485 was reachable):
slave 1, function 0x03 from register 0x0000, two registers forming a signed int32, high word
first, 0.01 mm per count, an out-of-range sentinel. Every one of these is a field of
``LaserProfile``, to be checked on the real sensor. The framing and CRC are minimalmodbus's.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import minimalmodbus
import serial

try:  # a pty or tty that vanished fails in termios calls, not as a SerialException
    from termios import error as _TermiosError
except ImportError:  # not POSIX
    class _TermiosError(Exception):
        pass

log = logging.getLogger(__name__)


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


class LaserSensor:
    """One laser on its own serial adapter. The port is opened by the caller or from the profile."""

    def __init__(self, profile: LaserProfile, port: serial.Serial | None = None):
        self.profile = profile
        self.port = port or serial.Serial(profile.port, profile.baudrate, timeout=profile.timeout_s,
                                          exclusive=True)
        try:  # an FTDI adapter adds 16 ms per exchange unless told otherwise (Linux only)
            self.port.set_low_latency_mode(True)
        except (AttributeError, NotImplementedError, ValueError, OSError) as exc:
            log.debug("low-latency mode not available on %s: %s", profile.port, exc)
        self.inst = minimalmodbus.Instrument(self.port, profile.slave, mode=minimalmodbus.MODE_RTU)
        self.inst.serial = self.port
        self.inst.clear_buffers_before_each_transaction = True
        self.rejected = 0

    def read(self) -> tuple[float, float, float | None] | None:
        """(request time, response time, mm or None out of range) on time.monotonic(); None when the
        exchange failed (timeout, CRC): counted in ``rejected``. A vanished port raises OSError."""
        t_req = time.monotonic()
        try:
            regs = self.inst.read_registers(self.profile.register, self.profile.count,
                                            functioncode=self.profile.function)
        except (minimalmodbus.ModbusException, ValueError) as exc:
            self.rejected += 1
            log.debug("laser %s: %s", self.profile.port, exc)
            return None
        except (serial.SerialException, OSError, _TermiosError) as exc:
            raise OSError(f"laser on {self.profile.port}: the port is gone ({exc})") from exc
        return t_req, time.monotonic(), decode_registers(regs, self.profile)

    def close(self) -> None:
        self.port.close()
