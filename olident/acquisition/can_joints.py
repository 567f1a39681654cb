"""Joint angles over CAN (docs/hardware.md §3): MyActuator RMD requests and replies, CANopen 0x6064.

Frames are decoded as a separate layer from the bus: a python-can ``Bus`` chosen by interface name
(``virtual`` in tests, ``socketcan``/``pcan``/``slcan`` on the bench) carries them, and raw traffic
can be logged beside the CSV with python-can's own writers.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

REQUEST_BASE, REPLY_BASE = 0x140, 0x240
CMD_STATUS2, CMD_MULTITURN = 0x9C, 0x92


@dataclass(frozen=True)
class RmdStatus:
    motor_id: int
    temperature_c: int
    current_a: float
    speed_dps: float
    angle_deg: float


def request(motor_id: int, cmd: int) -> tuple[int, bytes]:
    """(arbitration id, data) of an RMD read request."""
    return REQUEST_BASE + motor_id, bytes([cmd, 0, 0, 0, 0, 0, 0, 0])


def decode_reply(arbitration_id: int, data: bytes, version: int = 4, encoder_counts: int = 16384):
    """An RMD reply: RmdStatus for 0x9C, multi-turn degrees for 0x92; None if not an RMD reply.

    ``version`` 4: 0x9C bytes 6–7 are the output angle in whole degrees (int16); 0x92 bytes 4–7
    int32 ×0.01°. Versions 1–2 (older RMD/LK): 0x9C bytes 6–7 a 14-bit encoder count (uint16), 0x92
    bytes 1–7 a 56-bit signed count ×0.01°.
    """
    if not REPLY_BASE < arbitration_id <= REPLY_BASE + 32 or len(data) != 8:
        return None
    mid = arbitration_id - REPLY_BASE
    if data[0] == CMD_STATUS2:
        temp = struct.unpack_from("<b", data, 1)[0]
        cur, spd = struct.unpack_from("<hh", data, 2)
        if version >= 4:
            (ang,) = struct.unpack_from("<h", data, 6)
            angle = float(ang)
        else:
            (enc,) = struct.unpack_from("<H", data, 6)
            angle = 360.0 * (enc % encoder_counts) / encoder_counts
        return RmdStatus(mid, temp, cur * 0.01, float(spd), angle)
    if data[0] == CMD_MULTITURN:
        if version >= 4:
            (v,) = struct.unpack_from("<i", data, 4)
        else:
            v = int.from_bytes(data[1:8], "little", signed=True)
        return mid, v * 0.01
    return None


def encode_status_reply(motor_id: int, temperature_c: int, current_a: float, speed_dps: float, angle_deg: float):
    """What a V4 motor answers to 0x9C (for the simulated motor and tests)."""
    return REPLY_BASE + motor_id, struct.pack("<BbhhH", CMD_STATUS2, temperature_c, int(round(current_a / 0.01)),
                                              int(round(speed_dps)), int(round(angle_deg)) & 0xFFFF)


def encode_multiturn_reply(motor_id: int, angle_deg: float):
    return REPLY_BASE + motor_id, bytes([CMD_MULTITURN, 0, 0, 0]) + struct.pack("<i", int(round(angle_deg / 0.01)))


def decode_canopen_position(data: bytes, offset: int = 0, counts_per_rev: int = 4096) -> float:
    """Position actual value (0x6064, INTEGER32 counts) mapped into a TPDO, in degrees."""
    (counts,) = struct.unpack_from("<i", data, offset)
    return 360.0 * counts / counts_per_rev
