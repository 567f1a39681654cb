"""A fake CiA-402 drive: canopen's ``LocalNode`` with the object dictionary olident configures,
in cyclic synchronous position mode, its shaft a :class:`~.devices.Servo` that moves towards the
target at a limited speed. It applies RPDO1 (as mapped over SDO by the host) at each SYNC and
answers with TPDO1; RPDO1's event timer (0x1400:05) is its deadline: silent host, quick stop."""
from __future__ import annotations

import struct
import threading
import time

import can
import canopen

from olident.protocols.cia402 import CW_ENABLE, CW_QUICK_STOP, CW_SHUTDOWN, CW_SWITCH_ON, object_dictionary
from olident.sim.devices import Servo, ServoBank

STATUS = {"switch on disabled": 0x0040, "ready": 0x0021, "switched on": 0x0023, "enabled": 0x0027,
          "quick stop": 0x0007}
_SIZES = {8: "<b", 16: "<H", 32: "<i"}


class FakeDrives:
    """Fake CiA-402 drives (node ID → start angle °) on one python-can bus."""

    def __init__(self, channel: str, start_deg: dict, counts_per_rev: int = 4096, interface: str = "virtual",
                 max_speed_dps: float = 120.0, bandwidth_hz: float = 20.0):
        self.bus = can.Bus(interface=interface, channel=channel, receive_own_messages=False)
        self.net = canopen.Network(self.bus)
        self.net.notifier = can.Notifier(self.bus, self.net.listeners, 0.1)
        self.cpr = counts_per_rev
        self.bank = ServoBank({n: Servo(a, max_speed_dps, bandwidth_hz, on_timeout="stopped")
                               for n, a in start_deg.items()})
        self.nodes, self.state, self.pending = {}, {}, {}
        self.log: list = []           # (monotonic time, node, controlword)
        self._silent: set = set()
        self._lock = threading.Lock()
        for n in start_deg:
            node = canopen.LocalNode(n, object_dictionary())
            node.add_read_callback(self._reader(n))
            self.net.add_node(node)
            self.nodes[n] = node
            self.state[n] = "switch on disabled"
            self.net.subscribe(0x200 + n, self._rpdo(n))
        self.net.subscribe(0x80, self._on_sync)

    def silence(self, n: int) -> None:
        self._silent.add(n)

    def jam(self, n: int) -> None:
        with self.bank.lock:
            self.bank.servos[n].jammed = True

    def angle(self, n: int) -> float:
        return self.bank.angle(n)

    def _reader(self, n):
        def read(index, subindex, od):
            if index == 0x6064:
                return int(round(self.bank.angle(n) * self.cpr / 360.0))
            if index == 0x6041:
                return STATUS[self._status(n)]
            return None
        return read

    def _status(self, n) -> str:
        with self.bank.lock:
            mode = self.bank.servos[n].mode
        if self.state[n] == "enabled" and mode == "stopped":
            return "quick stop"      # its own deadline tripped
        return self.state[n]

    def _mapping(self, n: int, base: int) -> list:
        store = self.nodes[n].data_store.get(base, {})
        count = store.get(0, b"\0")[0]
        return [int.from_bytes(store.get(i, bytes(4)), "little") for i in range(1, count + 1)]

    def _rpdo(self, n):
        def on(can_id, data, timestamp):
            if n in self._silent:
                return
            values, off = {}, 0
            for entry in self._mapping(n, 0x1600):
                index, bits = entry >> 16, entry & 0xFF
                values[index] = struct.unpack_from(_SIZES[bits], data, off)[0]
                off += bits // 8
            with self._lock:
                self.pending[n] = values
            with self.bank.lock:
                sv = self.bank.servos[n]
                sv.last_rx = time.monotonic()
                timer = self.nodes[n].data_store.get(0x1400, {}).get(5)
                sv.timeout_s = int.from_bytes(timer, "little") / 1e3 if timer else 0.0
        return on

    def _apply(self, n: int, values: dict) -> None:
        cw = values.get(0x6040)
        if cw is not None:
            self.log.append((time.monotonic(), n, cw))
        with self.bank.lock:
            sv = self.bank.servos[n]
            if cw == CW_SHUTDOWN:
                self.state[n], sv.mode = "ready", "off"
            elif cw == CW_SWITCH_ON:
                self.state[n] = "switched on"
            elif cw == CW_ENABLE and self.state[n] in ("switched on", "enabled"):
                self.state[n] = "enabled"
                if sv.mode != "stopped":     # quick stop active stays until the host re-enables from scratch
                    sv.mode = "position"
                    if 0x607A in values:
                        sv.target = values[0x607A] * 360.0 / self.cpr
            elif cw == CW_QUICK_STOP:
                self.state[n], sv.mode, sv.target = "quick stop", "stopped", sv.angle

    def _on_sync(self, can_id, data, timestamp):
        for n, node in self.nodes.items():
            if n in self._silent:
                continue
            with self._lock:
                values = self.pending.pop(n, None)
            if values:
                self._apply(n, values)
            if node.nmt.state != "OPERATIONAL":
                continue
            out = b""
            for entry in self._mapping(n, 0x1A00):
                index, bits = entry >> 16, entry & 0xFF
                v = {0x6041: STATUS[self._status(n)], 0x6064: int(round(self.bank.angle(n) * self.cpr / 360.0))}[index]
                out += struct.pack(_SIZES[bits], v)
            if out:
                self.bus.send(can.Message(arbitration_id=0x180 + n, data=out, is_extended_id=False))

    def stop(self) -> None:
        self.net.notifier.stop(1.0)
        self.bank.stop()
        self.bus.shutdown()
