"""CiA 301/402 as olident uses them (cyclic synchronous position): the controlword and statusword bits, the interpolation time period 0x60C2 as value × 10^index s, and the object dictionary subset with its standard indices and types (for drives without an EDS of their own, and for the fake drive's LocalNode)."""
from __future__ import annotations

from canopen import objectdictionary as od

CSP = 8


CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE, CW_QUICK_STOP = 0x06, 0x07, 0x0F, 0x02


SW_FAULT = 0x0008


def interpolation_period(period_s: float):
    """0x60C2's (value, index): the period as an 8-bit value × 10^index s, exactly; None if it cannot be."""
    for index in (-3, -4, -5):
        v = period_s * 10.0 ** -index
        if abs(v - round(v)) < 1e-6 and 1 <= round(v) <= 255:
            return int(round(v)), index
    return None


def _var(name, index, sub=0, dtype=od.UNSIGNED32, access="rw", default=0):
    v = od.ODVariable(name, index, sub)
    v.data_type, v.access_type, v.default = dtype, access, default
    return v


def _record(name, index, members):
    r = od.ODRecord(name, index)
    for m in members:
        r.add_member(m)
    return r


def object_dictionary() -> od.ObjectDictionary:
    """The CiA 301/402 objects olident reads and writes, with their standard indices and types."""
    d = od.ObjectDictionary()
    d.add_object(_var("Device type", 0x1000, dtype=od.UNSIGNED32, access="ro", default=0x00020192))
    d.add_object(_var("Producer heartbeat time", 0x1017, dtype=od.UNSIGNED16, default=0))
    for base, kind, cob in ((0x1400, "RPDO", 0x200), (0x1800, "TPDO", 0x180)):
        d.add_object(_record(f"{kind} 1 communication parameter", base, [
            _var("Highest sub-index supported", base, 0, od.UNSIGNED8, "ro", 6),
            _var(f"COB-ID {kind}", base, 1, od.UNSIGNED32, "rw", cob | 0x80000000),
            _var("Transmission type", base, 2, od.UNSIGNED8, "rw", 255),
            _var("Inhibit time", base, 3, od.UNSIGNED16, "rw", 0),
            _var("Event timer", base, 5, od.UNSIGNED16, "rw", 0),
            _var("SYNC start value", base, 6, od.UNSIGNED8, "rw", 0)]))
        m = base + 0x200
        d.add_object(_record(f"{kind} 1 mapping parameter", m, [
            _var("Number of mapped objects", m, 0, od.UNSIGNED8, "rw", 0),
            *[_var(f"Mapped object {i}", m, i, od.UNSIGNED32, "rw", 0) for i in range(1, 5)]]))
    d.add_object(_var("Abort connection option code", 0x6007, dtype=od.INTEGER16, default=1))
    d.add_object(_var("Controlword", 0x6040, dtype=od.UNSIGNED16, default=0))
    d.add_object(_var("Statusword", 0x6041, dtype=od.UNSIGNED16, access="ro", default=0))
    d.add_object(_var("Quick stop option code", 0x605A, dtype=od.INTEGER16, default=2))
    d.add_object(_var("Modes of operation", 0x6060, dtype=od.INTEGER8, default=0))
    d.add_object(_var("Modes of operation display", 0x6061, dtype=od.INTEGER8, access="ro", default=0))
    d.add_object(_var("Position actual value", 0x6064, dtype=od.INTEGER32, access="ro", default=0))
    d.add_object(_var("Target position", 0x607A, dtype=od.INTEGER32, default=0))
    d.add_object(_record("Interpolation time period", 0x60C2, [
        _var("Highest sub-index supported", 0x60C2, 0, od.UNSIGNED8, "ro", 2),
        _var("Interpolation time period value", 0x60C2, 1, od.UNSIGNED8, "rw", 1),
        _var("Interpolation time index", 0x60C2, 2, od.INTEGER8, "rw", -3)]))
    return d
