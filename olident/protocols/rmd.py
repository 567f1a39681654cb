"""Joint angles over CAN (docs/hardware.md §3): MyActuator RMD requests, commands and replies, CANopen 0x6064.

The RMD frames follow MyActuator's "Servo Motor Control Protocol" V4.2 (2024.05, applicable driver V3),
§1.1 (identifiers 0x140 + ID out, 0x240 + ID back, standard frames, DLC 8, little-endian fields) and
§2.12 (0x92), §2.15 (0x9C), §2.17 (0x80), §2.18 (0x81), §2.21 (0xA4) and §2.30 (0xB3). 0x88 (motor
running) is not in V4.2: it is the older V2/V3 protocols' "resume after 0x81", sent only to
``protocol_version`` 2 motors.

Frames are decoded as a separate layer from the bus: a python-can ``Bus`` chosen by interface name
(``virtual`` in tests, ``socketcan``/``pcan``/``slcan`` on the bench) carries them, and raw traffic
can be logged beside the CSV with python-can's own writers.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

REQUEST_BASE, REPLY_BASE = 0x140, 0x240
CMD_STATUS2, CMD_MULTITURN = 0x9C, 0x92
CMD_OFF, CMD_STOP, CMD_RUN = 0x80, 0x81, 0x88          # shutdown (output off), stop (hold), running (V2)
CMD_POSITION = 0xA4                                    # absolute position closed loop with a speed limit
CMD_COMM_TIMEOUT = 0xB3                                # communication interruption protection time, ms
# commands whose reply carries the status-2 fields (temperature, iq, speed, angle): V4.2 §2.15, §2.19–2.21
STATUS2_REPLIES = (CMD_STATUS2, 0xA1, 0xA2, CMD_POSITION, 0xA8)
ECHO_REPLIES = (CMD_OFF, CMD_STOP, CMD_RUN, CMD_COMM_TIMEOUT)   # the motor answers with the frame it got
MAX_TARGET_CDEG = 2 ** 31 - 1


@dataclass(frozen=True)
class RmdStatus:
    motor_id: int
    temperature_c: int
    current_a: float
    speed_dps: float
    angle_deg: float
    command: int = CMD_STATUS2     # the command this is the reply to (0x9C, or 0xA4 when driving)


@dataclass(frozen=True)
class RmdEcho:
    """A motor's echo of 0x80, 0x81, 0x88 or 0xB3 (its proof that the command arrived)."""
    motor_id: int
    command: int
    value: int = 0                 # 0xB3: the protection time it took, ms


def command(motor_id: int, cmd: int, value: int = 0) -> tuple[int, bytes]:
    """(arbitration id, data) of 0x80 off, 0x81 stop, 0x88 running or 0xB3 protection time ``value`` ms."""
    if cmd not in ECHO_REPLIES:
        raise ValueError(f"0x{cmd:02X} is not one of olident's RMD commands without arguments")
    if cmd == CMD_COMM_TIMEOUT:
        if not 0 <= value < 2 ** 32:
            raise ValueError(f"communication timeout {value} ms is outside 0…2^32−1")
        return REQUEST_BASE + motor_id, bytes([cmd, 0, 0, 0]) + struct.pack("<I", value)
    return REQUEST_BASE + motor_id, bytes([cmd, 0, 0, 0, 0, 0, 0, 0])


def position_command(motor_id: int, angle_deg: float, max_speed_dps: float) -> tuple[int, bytes]:
    """0xA4: go to ``angle_deg`` (multi-turn, 0.01°/LSB int32) at most ``max_speed_dps`` (1 dps/LSB uint16).

    The speed is rounded down (never above the limit asked for) and must be at least 1 dps: 0 would
    mean "no limit" to the motor (V4.2 §2.21.1).
    """
    cdeg = int(round(angle_deg * 100.0))
    if not -MAX_TARGET_CDEG <= cdeg <= MAX_TARGET_CDEG:
        raise ValueError(f"target {angle_deg:g}° does not fit 0xA4's int32 of 0.01°")
    speed = int(max_speed_dps)
    if not 1 <= speed <= 0xFFFF:
        raise ValueError(f"0xA4 speed limit {max_speed_dps:g} °/s must be 1…65535 (0 means unlimited)")
    return REQUEST_BASE + motor_id, struct.pack("<BBHi", CMD_POSITION, 0, speed, cdeg)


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
    if data[0] in ECHO_REPLIES:
        return RmdEcho(mid, data[0], struct.unpack_from("<I", data, 4)[0] if data[0] == CMD_COMM_TIMEOUT else 0)
    if data[0] in STATUS2_REPLIES:
        temp = struct.unpack_from("<b", data, 1)[0]
        cur, spd = struct.unpack_from("<hh", data, 2)
        if version >= 4:
            (ang,) = struct.unpack_from("<h", data, 6)
            angle = float(ang)
        else:
            (enc,) = struct.unpack_from("<H", data, 6)
            angle = 360.0 * (enc % encoder_counts) / encoder_counts
        return RmdStatus(mid, temp, cur * 0.01, float(spd), angle, data[0])
    if data[0] == CMD_MULTITURN:
        if version >= 4:
            (v,) = struct.unpack_from("<i", data, 4)
        else:
            v = int.from_bytes(data[1:8], "little", signed=True)
        return mid, v * 0.01
    return None


def encode_status_reply(motor_id: int, temperature_c: int, current_a: float, speed_dps: float, angle_deg: float,
                        cmd: int = CMD_STATUS2):
    """What a V4 motor answers to 0x9C, or to 0xA4 (``cmd``): the status-2 fields (for the fakes and tests)."""
    clamp = lambda v: max(-32768, min(32767, int(round(v))))  # noqa: E731 - int16 fields saturate
    return REPLY_BASE + motor_id, struct.pack("<Bbhhh", cmd, temperature_c, clamp(current_a / 0.01),
                                              clamp(speed_dps), clamp(angle_deg))


def encode_multiturn_reply(motor_id: int, angle_deg: float):
    return REPLY_BASE + motor_id, bytes([CMD_MULTITURN, 0, 0, 0]) + struct.pack("<i", int(round(angle_deg / 0.01)))


def decode_canopen_position(data: bytes, offset: int = 0, counts_per_rev: int = 4096) -> float:
    """Position actual value (0x6064, INTEGER32 counts) mapped into a TPDO, in degrees."""
    (counts,) = struct.unpack_from("<i", data, offset)
    return 360.0 * counts / counts_per_rev
