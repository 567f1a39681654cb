"""Joint angles over CAN as a recorder device: the motors polled at the profile's rate (MyActuator RMD) or their TPDOs heard (CiA-402), every frame logged to can.csv by python-can's CSV writer."""
from __future__ import annotations

import select
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import can

from olident.acquisition.devices.base import Device
from olident.acquisition.storage import StorageError, WriterThread, cut_to_whole_rows
from olident.common.realtime import raise_priority
from olident.io.recording import CAN_CSV, JOINT_COLUMNS, JOINTS_CSV
from olident.protocols import cia402
from olident.protocols import rmd as can_joints

JOINTS = ("theta2", "theta3")   # the driven joints, in the order every table and frame pair uses


@dataclass(frozen=True)
class Mounting:
    """How each joint's angle follows from its motor's: θ = sign · motor angle + offset_deg
    (``[joints.mounting.theta2]``, ``[joints.mounting.theta3]``). A motor mounted the other way round,
    or whose zero is not the model's, is described here: joints.csv, plans, limits and the model are
    all in joint angles, the frames on the bus in the motor's own.

    Parameters
    ----------
    sign : tuple of int
        +1 or −1 for θ2 and θ3.
    offset_deg : tuple of float
        θ2's and θ3's angle when their motor reads 0 (°).
    """

    sign: tuple = (1, 1)
    offset_deg: tuple = (0.0, 0.0)

    @classmethod
    def from_profile(cls, jc: dict) -> Mounting:
        m = jc.get("mounting") or {}
        return cls(tuple(int(m.get(j, {}).get("sign", 1)) for j in JOINTS),
                   tuple(float(m.get(j, {}).get("offset_deg", 0.0)) for j in JOINTS))

    @property
    def identity(self) -> bool:
        return self.sign == (1, 1) and self.offset_deg == (0.0, 0.0)

    def joint(self, joint: str, motor_deg: float) -> float:
        i = JOINTS.index(joint)
        return self.sign[i] * motor_deg + self.offset_deg[i]

    def motor(self, joint: str, joint_deg: float) -> float:
        i = JOINTS.index(joint)
        return self.sign[i] * (joint_deg - self.offset_deg[i])


@dataclass(frozen=True)
class JointFrames:
    """How the joints' frames are read: what ``[joints]`` says of them beside the bus and the motors.

    Parameters
    ----------
    version : int
        MyActuator RMD protocol version (``protocol_version``; 4 by default).
    command : int
        The RMD read request polled each period: ``0x92`` (multi-turn angle, 0.01°; the default) or
        ``0x9C`` (status 2: whole degrees, with current and speed).
    counts_per_rev : int
        CiA-402: position counts per turn of the joint (``counts_per_rev``; 4096 by default).
    mounting : Mounting
        Each joint's sign and offset against its motor (``[joints.mounting]``; none by default).
    """

    version: int = 4
    command: int = can_joints.CMD_MULTITURN
    counts_per_rev: int = 4096
    mounting: Mounting = Mounting()

    @classmethod
    def from_profile(cls, jc: dict) -> JointFrames:
        """The frame details of a profile's ``[joints]`` section (its defaults where it says nothing).

        Parameters
        ----------
        jc : dict
            The ``[joints]`` section.

        Returns
        -------
        JointFrames
        """
        return cls(version=int(jc.get("protocol_version", 4)), counts_per_rev=int(jc.get("counts_per_rev", 4096)),
                   mounting=Mounting.from_profile(jc))


def _end_on_hang_up(bus) -> None:
    """python-can's socketcand client takes a closed connection for "no frame yet" for ever (the socket
    is readable, the read empty): its reading thread would spin, at real-time priority where granted.
    A server gone is made a CanError, which ends that thread and shows the bus as lost."""
    sock = getattr(bus, "_SocketCanDaemonBus__socket", None)   # python-can's own attribute (4.x)
    if sock is None:
        return
    real = bus._recv_internal

    def recv_internal(timeout):
        msg, filtered = real(timeout)
        if msg is None:
            try:
                readable, _, _ = select.select([sock], [], [], 0)
                closed = bool(readable) and sock.recv(1, socket.MSG_PEEK) == b""
            except OSError as exc:
                raise can.CanError(f"socketcand: {exc}") from exc
            if closed:
                raise can.CanError("the socketcand server closed the connection")
        return msg, filtered
    bus._recv_internal = recv_internal


@dataclass(frozen=True)
class CanBus:
    """Which CAN bus: a python-can interface and channel, and that interface's own options.

    Parameters
    ----------
    interface : str
        ``socketcan``, ``pcan``, ``slcan``, ``virtual``, ``socketcand`` (a bus served over TCP, as the
        simulated rig serves its motors) …
    channel : str or int
    options : dict
        Passed to ``can.Bus``: ``host`` and ``port`` for socketcand, ``bitrate`` …
    """

    interface: str
    channel: str | int
    options: dict = field(default_factory=dict)

    @classmethod
    def from_profile(cls, jc: dict, channel=None) -> CanBus:
        """The bus a profile's ``[joints]`` names (``channel`` replaces its own when given)."""
        interface = jc.get("interface", "socketcan")
        opts = {k: jc[k] for k in ("host", "port", "bitrate") if k in jc}
        if interface == "socketcand":
            opts["tcp_tune"] = True   # TCP_NODELAY: without it Nagle's algorithm holds frames back ~40 ms
        return cls(interface, jc["channel"] if channel is None else channel, opts)

    def open(self) -> can.BusABC:
        bus = can.Bus(interface=self.interface, channel=self.channel, **self.options)
        if self.interface == "socketcand":
            _end_on_hang_up(bus)
        return bus

    def __str__(self) -> str:
        where = f" at {self.options['host']}:{self.options['port']}" if "host" in self.options else ""
        return f"{self.interface}:{self.channel}{where}"


class JointsCan(Device):
    stream, columns = JOINTS_CSV, JOINT_COLUMNS

    def __init__(self, name, bus: CanBus, motors: dict[str, int], rate_hz: float, folder: Path,
                 protocol: str = "rmd", frames: JointFrames | None = None):
        super().__init__(name)
        frames = frames or JointFrames()
        self.protocol = protocol        # "rmd": polled; "canopen": the drives send TPDOs by themselves
        self.counts_per_rev = frames.counts_per_rev
        self.command = frames.command  # 0x92 (0.01°, the default) or 0x9C (whole degrees, with current and speed)
        self.bus = bus.open()
        self.motors = motors
        self.rate = rate_hz
        self.expected_hz = float(rate_hz)
        self.version = frames.version
        self.mounting = frames.mounting
        self.latest: dict[int, float] = {}
        self._lock = threading.Lock()
        self.folder = folder
        try:
            self.logger = can.Logger(str(folder / CAN_CSV))
            # can.csv is written by its own thread: neither a send (above all a stop) nor the notifier's
            # handling of replies ever waits for the disk
            self._can_log = WriterThread(self.logger.on_message_received, f"{name}-can.csv", self._log_failed)
            self._wrap_send()
            self.notifier = can.Notifier(self.bus, [self._realtime_once, self._can_log.put, *self._listeners()])
        except Exception:
            self.bus.shutdown()
            raise

    logger_name = CAN_CSV
    on_log_error = None                # called when can.csv fails (the drive wakes on it and stops the motors)

    @property
    def log_error(self) -> OSError | None:
        """The first failure to write can.csv (a full disk): it ends the run."""
        exc = self._can_log.error
        return exc if exc is None or isinstance(exc, OSError) else OSError(5, str(exc))

    def _log_failed(self) -> None:
        if self.on_log_error is not None:
            self.on_log_error()

    def _wrap_send(self) -> None:
        """can.csv keeps the frames olident sends too: the bus does not hand them back on every interface."""
        real = self.bus.send

        def send(msg, timeout=None):
            real(msg, timeout)
            self._can_log.put(can.Message(timestamp=time.time(), arbitration_id=msg.arbitration_id, data=msg.data,
                                          is_extended_id=msg.is_extended_id, is_rx=False))
        self.bus.send = send

    def _listeners(self) -> list:
        return [self._on_frame]

    def _realtime_once(self, _msg) -> None:
        """The notifier's thread (python-can's own) reads every reply: on its first frame it asks for the
        priority the device threads have (SCHED_RR where allowed)."""
        if not getattr(self, "_rt_done", False):
            self._rt_done = True
            raise_priority()

    def _on_frame(self, msg):
        if self.protocol == "canopen":  # TPDO1 of node n at COB-ID 0x180 + n, as the drive path maps it
            node = msg.arbitration_id - 0x180
            if node in self.motors.values():
                values = cia402.decode_pdo(cia402.TPDO1_MAP, bytes(msg.data))
                if values is None:     # another mapping: never read as a position
                    self.state.rejected += 1
                    return
                with self._lock:
                    self.latest[node] = (msg.timestamp, 360.0 * values[0x6064] / self.counts_per_rev)
            return
        r = can_joints.decode_reply(msg.arbitration_id, bytes(msg.data), self.version)
        if isinstance(r, can_joints.RmdStatus):
            mid, angle = r.motor_id, r.angle_deg
        elif isinstance(r, tuple):  # 0x92: multi-turn angle, 0.01°
            mid, angle = r
        else:
            return
        with self._lock:
            self.latest[mid] = (msg.timestamp, angle)

    def loop(self, stop, clock, emit):
        ids = [self.motors["theta2"], self.motors["theta3"]]
        period = 1.0 / self.rate
        nxt = time.monotonic()
        while not stop.is_set():
            t_req = time.monotonic()
            if self.protocol == "rmd":
                for mid in ids:
                    arb, data = can_joints.request(mid, self.command)
                    self.bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
            nxt += period  # on a deadline, so the poll rate does not sag by the loop's own time
            stop.wait(max(nxt - time.monotonic(), 0.0005))
            with self._lock:
                vals = [self.latest.pop(mid, None) for mid in ids]
            if self.log_error is not None:
                raise StorageError(self.log_error.errno or 5, f"{CAN_CSV}: {self.log_error.strerror or self.log_error}")
            if all(v is not None for v in vals):
                a2, a3 = self.mounting.joint("theta2", vals[0][1]), self.mounting.joint("theta3", vals[1][1])
                emit((clock(t_req + period / 2), a2, a3))
                self.state.last = f"θ2 {a2:.1f}° θ3 {a3:.1f}°"
            else:
                self.state.rejected += 1

    def close(self):
        self.notifier.stop()
        self._can_log.close()
        try:
            self.logger.stop()      # its last flush fails too on a full disk (the run already failed on the first)
        except OSError:
            pass
        finally:
            # python-can writes through a buffer: a failed flush leaves part of a row; a stream ends on a whole one
            cut_to_whole_rows(self.folder / CAN_CSV)
            self.bus.shutdown()
