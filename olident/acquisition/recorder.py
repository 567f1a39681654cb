"""The recorder: one thread per device, one clock, appending CSV writers, and run.json telling how
the run went (docs/formats.md). Samples are written as they arrive and fsynced about once a
second, so a crash loses at most the last second; a device that vanishes is reported while the
others go on.

run.json's final status says what happened and nothing more:

- ``complete``: every device delivered at least ``1 − RATE_TOLERANCE`` of the rows its rate
  promises over the run, and none was lost;
- ``degraded``: the run went to its end, but a device was lost or delivered too few rows (each
  stream's ``expected_rows`` and ``rows`` say which);
- ``interrupted``: Ctrl-C, SIGTERM or SIGHUP;
- ``aborted``: olident was driving the joints and the motion was cut short (Ctrl-C, SIGTERM, a motor
  silent or off its command, another device lost, the recording failing); run.json's ``drive`` says
  when the stop went out;
- ``failed``: the recording itself broke (a full disk, an unwritable folder), with the reason;
  every row written before it is whole (a partial last row is cut off).
"""
from __future__ import annotations

import collections
import errno
import gc
import json
import logging
import os
import queue
import signal
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import can

from .. import __version__
from . import can_joints, witmotion
from .laser import LaserProfile, LaserSensor
from ..recording import (CAN_CSV, IMU_COLUMNS, IMU_CSV, JOINT_COLUMNS, JOINTS_CSV, LASER_COLUMNS, RUN_JSON,
                         imu_stream_of)
from ..schemas import RECORDING as SCHEMA
from .transports import UdpListener

log = logging.getLogger(__name__)
GAP_PERIODS = 5         # a step between rows of more than 5 sample periods counts as a gap
RATE_TOLERANCE = 0.25
OVER_RATE = 2.0         # … and one delivering more than twice its promise has a wrong rate_hz   # a device delivering fewer than 75 % of its promised rows makes the run degraded
STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO, errno.EFBIG}


class StorageError(OSError):
    """Writing the Recording failed (disk full, read-only, I/O error): the run cannot go on."""

    def __str__(self) -> str:   # the message alone, without OSError's "[Errno N]"
        return self.strerror or super().__str__()


class Stop(BaseException):
    """A termination signal, raised in the main thread to end the run like Ctrl-C."""

    def __init__(self, signame: str):
        super().__init__(signame)
        self.signame = signame


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


class StreamWriter:
    """Appends rows to one CSV, one ``write`` call per row, fsynced at most once a second, thread-safe.

    A row either lands whole or not at all: when a write fails (a full disk), the file is cut back
    to the end of the last whole row and :class:`StorageError` is raised.
    """
    os_write = staticmethod(os.write)   # the one system call rows go through (tests inject a full disk)

    def __init__(self, path: Path, columns: tuple[str, ...]):
        self.path = path
        self.columns = columns
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.size = 0
        self.rows = 0
        self.gaps = 0            # steps between rows longer than gap_s (set from the device's rate)
        self.gap_s: float | None = None
        self._last_t = None
        self._last_sync = time.monotonic()
        self._lock = threading.Lock()
        self._append((",".join(columns) + "\n").encode())

    def _append(self, data: bytes) -> None:
        try:
            n = self.os_write(self.fd, data)
            while n < len(data):   # a short write: the rest, or the error that stopped it
                n += self.os_write(self.fd, data[n:])
        except OSError as exc:
            try:
                os.ftruncate(self.fd, self.size)   # no partial row
            except OSError:
                pass
            raise StorageError(exc.errno, f"{self.path.name}: {exc.strerror or exc}") from None
        self.size += len(data)

    def write(self, row) -> None:
        line = ",".join("" if v is None else (f"{v:.6f}" if isinstance(v, float) else str(v)) for v in row)
        with self._lock:
            self._append((line + "\n").encode())
            self.rows += 1
            t = row[0]
            if self.gap_s is not None and self._last_t is not None and t - self._last_t > self.gap_s:
                self.gaps += 1
            self._last_t = t
            now = time.monotonic()
            if now - self._last_sync >= 1.0:
                os.fsync(self.fd)
                self._last_sync = now

    def close(self) -> None:
        with self._lock:
            if self.fd < 0:
                return
            try:
                os.fsync(self.fd)
            except OSError:
                pass
            os.close(self.fd)
            self.fd = -1


class WriterThread:
    """Items handed to the disk by their own thread, in order: a slow write or fsync never holds up
    the thread that produced them (the drive's commands, above all its stop). The first failure is
    kept in ``error``, the items after it dropped, and ``on_error()`` called (it ends the run)."""

    def __init__(self, write: Callable, name: str, on_error: Callable | None = None):
        self.write, self.on_error = write, on_error
        self.q = queue.SimpleQueue()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def put(self, item) -> None:
        self.q.put(item)

    def _run(self) -> None:
        while True:
            item = self.q.get()
            if item is None:
                return
            if self.error is not None:
                continue
            try:
                self.write(item)
            except BaseException as exc:  # noqa: BLE001 - kept; the run ends on it
                self.error = exc
                if self.on_error is not None:
                    self.on_error()

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued (at most ``timeout_s``), then end the thread."""
        self.q.put(None)
        self.thread.join(timeout_s)


@dataclass
class DeviceState:
    name: str
    status: str = "starting"
    reason: str | None = None
    rejected: int = 0
    rejected_by: dict = field(default_factory=dict)   # what was dropped, by reason
    last: str = ""
    stats: dict = field(default_factory=dict)


class Device:
    """A device thread: ``loop`` runs until ``stop`` is set, calling ``emit(row)`` per sample.

    ``expected_hz``: the rows per second the device promises (its profile's rate), or None.
    """
    stream: str
    columns: tuple[str, ...]
    expected_hz: float | None = None

    def __init__(self, name: str):
        self.state = DeviceState(name)
        self.emit_to = None    # set by the recorder: emit_to(stream, row) for a device with several streams

    def streams(self) -> list[str]:
        """Every stream this device writes (most devices: one)."""
        return [self.stream]

    def loop(self, stop: threading.Event, clock: Callable[[float], float], emit) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass


class ImuStream(Device):
    """A WitMotion IMU: the WT901WIFI's UDP stream (the default), the same over TCP (``TCPIP:ip,port``
    mode), or a wired WT901 / the WIFI unit's 9600-baud USB port over a serial port.

    Network transports keep only the ``sensor`` address's bytes and, for the WT901WIFI, only frames
    carrying ``device_id``. Several WT901WIFI sensors sending to one port are told apart by their
    IDs: ``device_id`` may be a list, the first sensor's rows go to imu.csv and each other's to
    ``imu-<ID>.csv``. The receiving thread only timestamps bytes into a bounded queue; this
    device's own thread parses them, so a slow parse never makes the socket drop real frames.
    Everything dropped is counted by reason (``rejected_by`` in run.json).
    """
    stream, columns = IMU_CSV, IMU_COLUMNS
    QUEUE_BYTES = 8 << 20   # received bytes waiting to be parsed: seconds of data at any real rate

    def __init__(self, name, transport: str = "udp", fmt: str = "wt901wifi", bind: str = "127.0.0.1", port=1399,
                 device: str | None = None, baudrate: int = 115200, sensor: str | None = None,
                 device_id: str | list[str] | None = None):
        super().__init__(name)
        self.parser = witmotion.PARSERS[fmt]()
        ids = [device_id] if isinstance(device_id, str) else list(device_id or [])
        self.device_id = ids[0] if ids else None
        self.route = {i: (IMU_CSV if k == 0 else imu_stream_of(i)) for k, i in enumerate(ids)}
        self.source = None
        self._datagrams = transport == "udp"   # each datagram ends where a frame ends
        if transport == "udp":
            self.source = UdpListener(bind, port, sensor)
            self._read = self.source.recv
        elif transport == "tcp":
            from .transports import TcpListener
            self.source = TcpListener(bind, port, sensor)
            self._read = self.source.recv
        elif transport == "serial":
            import serial
            self.source = serial.Serial(device, baudrate, timeout=0.1, exclusive=True)

            def read():
                data = self.source.read(max(1, self.source.in_waiting))
                return (time.monotonic(), data) if data else None
            self._read = read
        else:
            raise ValueError(f"unknown IMU transport {transport!r}: udp, tcp or serial")
        self.dropped = Counter()

    def _receive(self, stop, q: "queue.Queue") -> None:
        while not stop.is_set():
            got = self._read()
            if got is None:
                continue
            with self._qlock:
                full = self._queued + len(got[1]) > self.QUEUE_BYTES
                if not full:
                    self._queued += len(got[1])
            if full:   # a flood: drop here, in the receiving thread, before it costs any parsing
                self.dropped["queue_full"] += 1
            else:
                q.put_nowait(got)

    def loop(self, stop, clock, emit):
        q: queue.Queue = queue.Queue()
        self._queued, self._qlock = 0, threading.Lock()
        rx = threading.Thread(target=self._receive, args=(stop, q), name=f"{self.state.name}-rx", daemon=True)
        rx.start()
        arrivals: collections.deque = collections.deque()   # (stream position after a read, its time)
        received = 0
        try:
            while not (stop.is_set() and q.empty()):
                try:
                    t, data = q.get(timeout=0.1)
                except queue.Empty:
                    if not rx.is_alive():
                        break
                    continue
                with self._qlock:
                    self._queued -= len(data)
                received += len(data)
                arrivals.append((received, t))
                samples = self.parser.feed(data, boundary=self._datagrams)
                self._emit(samples, self._stamps(samples, arrivals, t, clock), emit)
                self._count()
            if arrivals and hasattr(self.parser, "flush"):
                # the stream has ended: a whole frame left at its very end counts, when its bytes came
                samples = self.parser.flush()
                self._emit(samples, self._stamps(samples, arrivals, arrivals[-1][1], clock), emit)
        finally:
            rx.join(1.0)
            self._count()

    def _stamps(self, samples, arrivals, t_now: float, clock) -> list[float]:
        """Each sample's host time: when the read that completed its bytes arrived. A frame that
        waited for the next header is stamped with its own read's time, not the one that followed."""
        ends = getattr(self.parser, "ends", None)
        if not samples:
            return []
        if ends is None or len(ends) != len(samples):   # parsers that emit as soon as a frame is whole
            return [clock(t_now)] * len(samples)
        out = []
        for e in ends:
            while len(arrivals) > 1 and arrivals[0][0] < e:
                arrivals.popleft()
            out.append(clock(arrivals[0][1]))
        return out

    def _emit(self, samples, stamps: list[float], emit) -> None:
        for s, t_s in zip(samples, stamps):
            row = (t_s, s.device_time_s, *s.acc_g, *s.gyro_dps, *s.angle_deg, s.temp_c)
            if self.route:
                stream = self.route.get((s.extra or {}).get("device_id"))
                if stream is None:
                    self.dropped["foreign_device_id"] += 1
                    continue
                if stream != self.stream:
                    self.emit_to(stream, row)
                    continue
            emit(row)
            self.state.last = f"acc_z {s.acc_g[2]:.3f} g"

    def streams(self) -> list[str]:
        return [self.stream] + [s for s in self.route.values() if s != self.stream]

    def sensor_of(self, stream: str) -> str:
        return next((i for i, s in self.route.items() if s == stream), "?")

    def _count(self) -> None:
        by = dict(getattr(self.source, "rejected", {}))
        by.update(self.dropped)
        if self.parser.rejected_bytes:
            by["unframed_bytes"] = self.parser.rejected_bytes
        self.state.rejected_by = by
        self.state.rejected = sum(by.values())

    def close(self):
        self.source.close()


class LaserPoll(Device):
    columns = LASER_COLUMNS

    def __init__(self, name, profile: LaserProfile):
        super().__init__(name)
        self.stream = f"{name}.csv"
        self.profile = profile
        self.expected_hz = float(profile.rate_hz)
        self.sensor = LaserSensor(profile)

    def loop(self, stop, clock, emit):
        period = 1.0 / self.profile.rate_hz
        nxt = time.monotonic()
        while not stop.is_set():
            got = self.sensor.read()  # OSError when the port vanishes: the recorder reports it
            if got is not None:
                t_req, t_resp, mm = got
                emit((clock(t_resp), mm))
                lat = 1e3 * (t_resp - t_req)
                self.state.stats["latency_ms_max"] = max(self.state.stats.get("latency_ms_max", 0.0), lat)
                n = self.state.stats["reads"] = self.state.stats.get("reads", 0) + 1
                m = self.state.stats.get("latency_ms_mean", 0.0)
                self.state.stats["latency_ms_mean"] = m + (lat - m) / n
                self.state.last = "out of range" if mm is None else f"{mm:.2f} mm"
            self.state.rejected = self.sensor.rejected
            nxt += period
            delay = nxt - time.monotonic()
            if delay > 0:
                stop.wait(delay)
            else:
                nxt = time.monotonic()

    def close(self):
        self.sensor.close()


class JointsCan(Device):
    stream, columns = JOINTS_CSV, JOINT_COLUMNS

    def __init__(self, name, interface, channel, motors: dict[str, int], rate_hz: float, folder: Path,
                 version: int = 4, command: int = can_joints.CMD_MULTITURN, protocol: str = "rmd",
                 counts_per_rev: int = 4096):
        super().__init__(name)
        self.protocol = protocol        # "rmd": polled; "canopen": the drives send TPDOs by themselves
        self.counts_per_rev = counts_per_rev
        self.command = command  # 0x92 (0.01°, the default) or 0x9C (whole degrees, with current and speed)
        self.bus = can.Bus(interface=interface, channel=channel)
        self.motors = motors
        self.rate = rate_hz
        self.expected_hz = float(rate_hz)
        self.version = version
        self.latest: dict[int, float] = {}
        self._lock = threading.Lock()
        try:
            self.logger = can.Logger(str(folder / CAN_CSV))
            # can.csv is written by its own thread: neither a send (above all a stop) nor the notifier's
            # handling of replies ever waits for the disk
            self._can_log = WriterThread(self.logger.on_message_received, f"{name}-can.csv", self._log_failed)
            self._wrap_send()
            self.notifier = can.Notifier(self.bus, [self._can_log.put, *self._listeners()])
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

    def _on_frame(self, msg):
        if self.protocol == "canopen":  # TPDO1 of node n: COB-ID 0x180 + n, 0x6064 at offset 0
            node = msg.arbitration_id - 0x180
            if node in self.motors.values() and len(msg.data) >= 4:
                with self._lock:
                    self.latest[node] = (msg.timestamp, can_joints.decode_canopen_position(
                        bytes(msg.data), 0, self.counts_per_rev))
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
                emit((clock(t_req + period / 2), vals[0][1], vals[1][1]))
                self.state.last = f"θ2 {vals[0][1]:.1f}° θ3 {vals[1][1]:.1f}°"
            else:
                self.state.rejected += 1

    def close(self):
        self.notifier.stop()
        self._can_log.close()
        self.logger.stop()
        self.bus.shutdown()


@dataclass
class Recorder:
    folder: Path
    devices: list[Device]
    run_info: dict = field(default_factory=dict)

    def _streams(self, elapsed: float | None = None) -> dict:
        out = {}
        for d in self.devices:
            for stream in d.streams():
                if stream not in self.writers:
                    continue
                w = self.writers[stream]
                entry = {"rows": w.rows, "gaps": w.gaps, "device": d.state.name, "status": d.state.status,
                         "reason": d.state.reason, "rejected": d.state.rejected,
                         **({"rejected_by": dict(d.state.rejected_by)} if d.state.rejected_by else {}),
                         **{k: round(v, 3) for k, v in d.state.stats.items()}}
                if stream != d.stream:    # another sensor on the same listener
                    entry = {**entry, "device": f"{d.state.name} {d.sensor_of(stream)}", "rejected": 0}
                    entry.pop("rejected_by", None)
                if elapsed is not None:
                    entry["expected_hz"] = d.expected_hz
                    entry["expected_rows"] = int(d.expected_hz * elapsed) if d.expected_hz else None
                out[stream] = entry
        return out

    def _write_run(self, status: str, elapsed: float | None = None, **extra) -> None:
        drive = getattr(self, "_drive", None)
        doc = {"schema": SCHEMA, "status": status, "olident_version": __version__, "pid": os.getpid(),
               "start_utc": self._start_utc, "updated_utc": utc_now(), **self.run_info,
               "streams": self._streams(elapsed), **({"drive": dict(drive.outcome)} if drive is not None else {}),
               **extra}
        tmp = self.folder / (RUN_JSON + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2, ensure_ascii=False))
        os.replace(tmp, self.folder / RUN_JSON)

    def _shortfalls(self, elapsed: float) -> list[str]:
        """Why the run is degraded: devices lost, or delivering too few of their promised rows."""
        why = []
        for name, st in self._streams(elapsed).items():
            if st["status"] == "lost":
                why.append(f"{st['device']} lost ({st['reason']})")
            elif st["rows"] == 0:
                why.append(f"{st['device']} delivered no row")
            elif st["expected_rows"] is None:
                continue
            elif st["rows"] < (1 - RATE_TOLERANCE) * st["expected_rows"]:
                why.append(f"{st['device']} delivered {st['rows']} of {st['expected_rows']} rows "
                           f"({st['expected_hz']:g} Hz over {elapsed:.1f} s)")
            elif st["rows"] > OVER_RATE * max(st["expected_rows"], 1):
                why.append(f"{st['device']} delivered {st['rows']} rows, more than {OVER_RATE:g}× the "
                           f"{st['expected_rows']} its rate_hz = {st['expected_hz']:g} promises: is the profile's "
                           "rate the device's?")
        return why

    def run(self, duration_s: float | None, status_line: bool | None = None, t0: float | None = None) -> str:
        """Record until ``duration_s`` passes, Ctrl-C, SIGTERM or SIGHUP; returns the final status.

        ``t0``: the time.monotonic() origin of ``t_s`` (a simulated rig passes its own, so that its
        release and plan start land on the recording's clock); default: now.
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        self._start_utc = utc_now()
        self.writers = {}
        try:
            for d in self.devices:
                for stream in d.streams():
                    self.writers[stream] = w = StreamWriter(self.folder / stream, d.columns)
                    if d.expected_hz:
                        w.gap_s = GAP_PERIODS / d.expected_hz
                d.emit_to = lambda stream, row: self.writers[stream].write(row)
        except OSError as exc:
            for w in self.writers.values():
                w.close()
            why = f"cannot create the streams in {self.folder}: {exc.strerror or exc}"
            try:   # say so in run.json where the folder allows it; nothing was recorded
                self._write_run("failed", reason=why, streams={}, end_utc=utc_now(), duration_s=0.0)
            except OSError:
                why += f" (and no {RUN_JSON} could be written there)"
            raise StorageError(exc.errno, why) from None
        t0 = time.monotonic() if t0 is None else t0
        t_begin = time.monotonic()
        clock = lambda t: t - t0  # noqa: E731 - one clock and one t0 for all streams
        stop = self.stop_event = threading.Event()   # set by anything that ends the run; the drive wakes on it
        storage = []            # the first storage failure, from any thread: it ends the run
        lost = []               # a device lost while the drive moved the joints: it ends the run too
        threads = []
        drive = self._drive = next((d for d in self.devices if getattr(d, "drives", False)), None)
        switch = sys.getswitchinterval()

        def runner(dev: Device):
            dev.state.status = "recording"
            try:
                dev.loop(stop, clock, self.writers[dev.stream].write)
                dev.state.status = "stopped"
            except StorageError as exc:
                dev.state.status = "stopped"
                storage.append(str(exc))
                stop.set()      # the drive wakes on this and stops the motors at once
            except Exception as exc:  # noqa: BLE001 - a device failing must not stop the others
                dev.state.status = "lost"
                dev.state.reason = f"{type(exc).__name__}: {exc}"
                if drive is not None and dev is not drive and drive.moving:
                    # a motion whose measurement is lost is stopped: it could not be analysed anyway
                    lost.append(f"{dev.state.name} lost while the joints moved ({dev.state.reason})")
                    stop.set()
                    return
                print(f"\nolident record: {dev.state.name} lost at {clock(time.monotonic()):.1f} s: {exc}; "
                      "the other devices keep recording", file=sys.stderr)

        def on_signal(signum, _frame):
            raise Stop(signal.Signals(signum).name)

        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGHUP):
                old[sig] = signal.signal(sig, on_signal)
        from .status import StatusBoard
        tty = sys.stderr.isatty() if status_line is None else status_line
        board = StatusBoard(bool(tty))
        status, reason = None, None
        try:
            if drive is not None:
                # the commanding thread must not stall: it waits at most 1 ms for the GIL (not 5), and the
                # objects that exist now (numpy, scipy, pandas: a big heap) leave the collector's sight, so
                # a full collection scans only what the run allocates (40-55 ms: 25 periods at 500 Hz)
                sys.setswitchinterval(min(switch, 0.001))
                gc.freeze()
            self._write_run("recording")
            for d in self.devices:   # inside the try: a signal while they start still ends the run cleanly
                th = threading.Thread(target=runner, args=(d,), name=d.state.name, daemon=True)
                th.start()
                threads.append(th)
            last_beat = 0.0
            while not storage and not stop.is_set():
                el = time.monotonic() - t0
                # a driven plan that started later than planned (a slow arming, a longer ramp from the pose
                # read again) is not cut off by the duration: the recording runs until it has ended
                until = duration_s if drive is None or duration_s is None else max(duration_s, drive.needed_until())
                if duration_s is not None and el >= until:
                    break
                time.sleep(0.1)
                if el - last_beat >= 1.0:
                    try:
                        self._write_run("recording")  # a heartbeat: rows so far, updated_utc
                    except OSError as exc:
                        storage.append(f"{RUN_JSON}: {exc.strerror or exc}")
                        break
                    last_beat = el
                    board.update(el, duration_s, self._board_rows(time.monotonic() - t_begin))
        except KeyboardInterrupt:
            status, reason = "interrupted", "Ctrl-C"
        except Stop as exc:
            status, reason = "interrupted", exc.signame
        except Exception as exc:  # noqa: BLE001
            status, reason = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            stop.set()
            elapsed = time.monotonic() - t_begin   # the time the devices had, not the shutdown's
            if old:   # a second Ctrl-C or SIGTERM must not cut the final run.json short
                old.setdefault(signal.SIGINT, signal.getsignal(signal.SIGINT))
                for sig in old:
                    signal.signal(sig, signal.SIG_IGN)
            for d, th in zip(self.devices, threads):
                # the drive stops the motors first, then drains its rows to the disk: give it the time
                th.join(30.0 if d is drive else 2.0)
            for d in self.devices:
                try:
                    d.close()
                except Exception:  # noqa: BLE001 - closing a dead device may fail; the data is safe
                    pass
            for w in self.writers.values():
                w.close()
            not_started = drive is not None and drive.outcome.get("state") == "not started"
            if drive is not None and (drive.interrupted or (not_started and drive.abort_reason)):
                # the motion was cut short, or never began: say by what, the drive's own finding first
                why = drive.abort_reason or (lost[0] if lost else None) or (
                    f"the recording failed: {storage[0]}" if storage else None) or reason or "the recording ended"
                status, reason = "aborted", why
            elif drive is not None and drive.abort_reason and status is None and not storage:
                # the planned motion was complete; the stop came while the last pose was held
                status, reason = "degraded", f"after the planned motion: {drive.abort_reason}"
            elif storage:
                status, reason = "failed", storage[0]
            elif status is None:
                why = self._shortfalls(elapsed)
                status, reason = ("degraded", "; ".join(why)) if why else ("complete", None)
            if drive is not None and drive.outcome.get("stop_unconfirmed") and status in ("complete", "degraded"):
                why = f"the stop was not confirmed by {', '.join(drive.outcome['stop_unconfirmed'])}"
                status, reason = "degraded", "; ".join(r for r in (reason, why) if r)
            sys.setswitchinterval(switch)
            if drive is not None:
                gc.unfreeze()
            try:
                self._write_run(status, elapsed, end_utc=utc_now(), reason=reason,
                                duration_s=round(time.monotonic() - t0, 3), rate_tolerance=RATE_TOLERANCE)
            except OSError as exc:
                print(f"\nolident record: cannot write {RUN_JSON} ({exc.strerror or exc}); the streams are "
                      "closed with every whole row", file=sys.stderr)
            board.stop()
            for sig, handler in old.items():
                signal.signal(sig, handler)
        return status

    def _board_rows(self, elapsed: float) -> list:
        out = []
        for d in self.devices:
            for stream in d.streams():
                w = self.writers[stream]
                prev_n, prev_t = getattr(w, "_board", (0, 0.0))
                rate = (w.rows - prev_n) / max(elapsed - prev_t, 1e-9)
                w._board = (w.rows, elapsed)
                name = d.state.name if stream == d.stream else f"{d.state.name} {d.sensor_of(stream)}"
                out.append((name, rate, d.expected_hz, w.rows, w.gaps, d.state.rejected if stream == d.stream else 0,
                            d.state.last if stream == d.stream else ""))
        return out
