"""Fake devices: a Modbus RTU laser on a pseudo-terminal, RMD motors on a CAN bus, a WT901WIFI
sending UDP. Each runs in a daemon thread and stops with ``stop()``; none binds beyond 127.0.0.1."""
from __future__ import annotations

import asyncio
import os
import pty
import select
import socket
import threading
import time
import tty
from typing import Callable

import can

from .. import can_joints, witmotion
from ..laser import LaserProfile, encode_distance


class PtyLink:
    """Two pseudo-terminals joined back to back: the device serves one path, the driver opens the
    other, both real /dev/pts/N devices. ``cut()`` hangs the driver's side up, like an unplugged
    adapter."""

    def __init__(self) -> None:
        self._a = pty.openpty()
        self._b = pty.openpty()
        for fd in (*self._a, *self._b):
            tty.setraw(fd)
        self.device_path = os.ttyname(self._a[1])
        self.driver_path = os.ttyname(self._b[1])
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        am, bm = self._a[0], self._b[0]
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([am, bm], [], [], 0.05)
                for fd in ready:
                    data = os.read(fd, 4096)
                    os.write(bm if fd == am else am, data)
            except OSError:
                return

    def cut(self) -> None:
        """Close the driver side's master: its reads and writes fail from now on."""
        self._stop.set()
        self._thread.join(1.0)
        for fd in (self._b[0],):
            try:
                os.close(fd)
            except OSError:
                pass

    def stop(self) -> None:
        self.cut()
        for fd in (self._a[0], self._a[1], self._b[1]):
            try:
                os.close(fd)
            except OSError:
                pass


class ModbusLaser:
    """A laser as a pymodbus RTU server on a pty; ``value_mm()`` says what it measures now."""

    def __init__(self, profile: LaserProfile, value_mm: Callable[[], float | None], link: PtyLink | None = None):
        from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext

        self.link = link or PtyLink()
        self.profile = profile
        self.value_mm = value_mm
        laser = self

        class LiveBlock(ModbusSequentialDataBlock):
            def getValues(self, address, count=1):  # noqa: N802 - pymodbus's name
                regs = encode_distance(laser.value_mm(), laser.profile)
                start = address - 1 - laser.profile.register
                return [regs[i] if 0 <= i < len(regs) else 0 for i in range(start, start + count)]

        block = LiveBlock(0, [0] * (profile.register + profile.count + 2))
        store = ModbusSlaveContext(hr=block, ir=block)
        self._context = ModbusServerContext(slaves={profile.slave: store}, single=False)
        self._loop = asyncio.new_event_loop()
        self._server = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._ready = threading.Event()
        self._thread.start()
        self._ready.wait(5.0)

    def _run(self) -> None:
        from pymodbus.framer import FramerType
        from pymodbus.server import ModbusSerialServer

        asyncio.set_event_loop(self._loop)

        async def main():
            # pymodbus binds its transport to the running loop: build the server inside it
            self._server = ModbusSerialServer(self._context, framer=FramerType.RTU, port=self.link.device_path,
                                              baudrate=self.profile.baudrate)
            task = asyncio.ensure_future(self._server.serve_forever())
            await asyncio.sleep(0.2)
            self._ready.set()
            await task

        try:
            self._loop.run_until_complete(main())
        except (asyncio.CancelledError, RuntimeError):
            pass

    @property
    def port(self) -> str:
        return self.link.driver_path

    def stop(self) -> None:
        if self._server is not None:
            asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop)
        self._thread.join(2.0)
        self.link.stop()


class RmdMotors:
    """RMD V4 motors answering 0x9C and 0x92 requests on a python-can bus."""

    def __init__(self, channel: str, angles_deg: dict[int, Callable[[], float]], interface: str = "virtual"):
        self.bus = can.Bus(interface=interface, channel=channel, receive_own_messages=False)
        self.angles = angles_deg
        self._stop = threading.Event()
        self.answered = 0
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is None:
                continue
            mid = msg.arbitration_id - can_joints.REQUEST_BASE
            if mid not in self.angles or not msg.data:
                continue
            angle = self.angles[mid]()
            if msg.data[0] == can_joints.CMD_STATUS2:
                arb, data = can_joints.encode_status_reply(mid, 35, 0.5, 0.0, angle)
            elif msg.data[0] == can_joints.CMD_MULTITURN:
                arb, data = can_joints.encode_multiturn_reply(mid, angle)
            else:
                continue
            self.bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
            self.answered += 1

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self.bus.shutdown()


class Wt901WifiSender:
    """A WT901WIFI: sends its 54-byte frames over UDP to 127.0.0.1:port at ``rate_hz``."""

    def __init__(self, port: int, sample: Callable[[float], tuple], rate_hz: float = 200.0,
                 device_id: str = "WT5500000001", drop_every: int = 0, duration_s: float | None = None):
        self.addr = ("127.0.0.1", port)
        self.sample = sample
        self.rate = rate_hz
        self.device_id = device_id
        self.drop_every = drop_every
        self.duration = duration_s
        self.sent = 0
        self.dropped = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        n = 0
        while not self._stop.is_set():
            t = n / self.rate
            if self.duration is not None and t >= self.duration:
                return
            delay = t0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            acc, gyro, angle = self.sample(t)
            ms_total = int(round(t * 1000))
            clock = (26, 12, 13, 10 + (ms_total // 3_600_000) % 12, (ms_total // 60000) % 60,
                     (ms_total // 1000) % 60, ms_total % 1000)
            frame = witmotion.encode_wifi_frame(self.device_id, clock, acc, gyro, angle)
            n += 1
            if self.drop_every and n % self.drop_every == 0:
                self.dropped += 1  # a lost datagram, as Wi-Fi loses them
                continue
            self._sock.sendto(frame, self.addr)
            self.sent += 1

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._sock.close()
