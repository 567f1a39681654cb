"""The recorder: one thread per device, one clock, appending CSV writers, and run.json telling how
the run went (docs/formats.md). Samples are written as they arrive and fsynced about once a
second, so a crash loses at most the last second; a device that vanishes is reported while the
others go on.

run.json's final status says what happened and nothing more:

- ``complete``: every stream holds enough by the one rule ``analyze`` and ``fit`` apply when they
  read it (io/coverage.py: at most 5 % of the promised samples missing, 2 % of the rows empty, no gap over
  5 periods), and no
  device was lost;
- ``degraded``: the run went to its end, but a device was lost or a stream is short by that rule
  (each stream's ``expected_rows``, ``rows``, ``missing`` and ``longest_gap_ms`` say which);
- ``interrupted``: Ctrl-C, SIGTERM or SIGHUP;
- ``aborted``: olident was driving the joints and the motion was cut short (Ctrl-C, SIGTERM, a motor
  silent or off its command, another device lost, the recording failing); run.json's ``drive`` says
  when the stop went out;
- ``failed``: the recording itself broke (a full disk, an unwritable folder), with the reason;
  every row written before it is whole (a partial last row is cut off).
"""
from __future__ import annotations

import errno
import gc
import json
import logging
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from olident._version import __version__
from olident.acquisition.devices.base import Device, DriveControl
from olident.acquisition.status import StatusBoard
from olident.acquisition.storage import StorageError, StreamWriter, utc_now
from olident.common import stopping
from olident.common.realtime import raise_priority
from olident.io.coverage import MAX_EMPTY_FRACTION, MAX_GAP_PERIODS, MAX_MISSING_FRACTION, Tally
from olident.io.recording import RUN_JSON
from olident.io.schemas import RECORDING as SCHEMA

RESERVE = ".run.json.reserve"     # room on the disk kept for the last run.json (a full disk still gets it)
RESERVE_BYTES = 1 << 18

log = logging.getLogger(__name__)
GAP_PERIODS = MAX_GAP_PERIODS   # a step between rows of more than this many periods counts as a gap
OVER_RATE = 2.0         # a device delivering more than twice its promise has a wrong rate_hz


def _main_thread_policy():
    """SCHED_RR for the main thread while it records, where allowed (its signal handlers start every
    abort); returns what to put back, or None."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(os, "sched_getscheduler"):
        return None
    try:
        before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    except OSError:
        return None
    return before if raise_priority().get("policy") == "SCHED_RR" else None


def _restore_policy(before) -> None:
    if before is not None:
        try:
            os.sched_setscheduler(0, before[0], os.sched_param(before[1]))
        except OSError:
            pass


class Stop(BaseException):
    """A termination signal, raised in the main thread to end the run like Ctrl-C."""

    def __init__(self, signame: str):
        super().__init__(signame)
        self.signame = signame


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
                    cov = w.tally.coverage(entry["expected_rows"])
                    entry.update(cov.summary())
                    entry["_shortfall"] = cov.shortfall()
                out[stream] = entry
        return out

    def _write_run(self, status: str, elapsed: float | None = None, **extra) -> None:
        drive = getattr(self, "_drive", None)
        streams = {k: {f: v for f, v in st.items() if not f.startswith("_")} for k, st in self._streams(elapsed).items()}
        doc = {"schema": SCHEMA, "status": status, "olident_version": __version__, "pid": os.getpid(),
               "start_utc": self._start_utc, "updated_utc": utc_now(), **self.run_info,
               **({"priority": dict(self._priority)} if getattr(self, "_priority", None) else {}),
               "streams": streams, **({"drive": dict(drive.outcome)} if drive is not None else {}),
               **extra}
        text = json.dumps(doc, indent=2, ensure_ascii=False)
        tmp, reserve = self.folder / (RUN_JSON + ".tmp"), self.folder / RESERVE
        for attempt in (0, 1):
            try:
                tmp.write_text(text)
                os.replace(tmp, self.folder / RUN_JSON)
                break
            except OSError as exc:
                tmp.unlink(missing_ok=True)        # never a .tmp left behind
                if attempt == 0 and status != "recording" and exc.errno in (errno.ENOSPC, errno.EDQUOT) \
                        and reserve.exists():
                    reserve.unlink()               # the space set aside at the start, for this write
                    continue
                if status == "recording":          # a heartbeat: the final write says how the run ended
                    return
                raise
        if status != "recording":
            reserve.unlink(missing_ok=True)

    def _reserve_space(self) -> None:
        """Set aside room on the disk for the last run.json, so that a full disk still gets the true one."""
        try:
            fd = os.open(self.folder / RESERVE, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        except OSError:
            return
        try:
            os.posix_fallocate(fd, 0, RESERVE_BYTES)
        except (AttributeError, OSError):
            try:
                os.write(fd, b"\0" * RESERVE_BYTES)
            except OSError:
                pass
        finally:
            os.close(fd)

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
            elif st["_shortfall"]:        # the rule analyze and fit apply to the same file
                why.append(f"{st['_shortfall']} ({st['device']}, {st['rows']} rows, {st['expected_hz']:g} Hz "
                           f"over {elapsed:.1f} s)")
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
        self._open_streams()
        t0 = time.monotonic() if t0 is None else t0
        self._t_begin = time.monotonic()
        self._clock = lambda t: t - t0  # noqa: E731 - one clock and one t0 for all streams
        self.stop_event = threading.Event()   # set by anything that ends the run; the drive wakes on it
        self._storage: list[str] = []  # the first storage failure, from any thread: it ends the run
        self._lost: list[str] = []     # a device lost while the drive moved the joints: it ends the run too
        self._threads: list[threading.Thread] = []
        self._priority: dict = {}      # what each device thread was granted (run.json "priority")
        self._drive = next((d for d in self.devices if isinstance(d, DriveControl)), None)
        switch = sys.getswitchinterval()
        policy = _main_thread_policy()   # the thread that catches Ctrl-C and SIGTERM has a deadline too
        old = self._trap_signals()
        board = StatusBoard(bool(sys.stderr.isatty() if status_line is None else status_line))
        status, reason = None, None
        try:
            if stopping.asked:   # a signal before these handlers, its exception swallowed on the way
                name = stopping.asked[0]
                stopping.clear()   # honoured once: the next run in this process starts afresh
                raise Stop(name)
            self._start_devices(switch)   # inside the try: a signal while they start still ends the run cleanly
            self._supervise(duration_s, t0, board)
        except KeyboardInterrupt:
            status, reason = "interrupted", "Ctrl-C"
        except Stop as exc:
            status, reason = "interrupted", exc.signame
        except Exception as exc:  # noqa: BLE001
            status, reason = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            self.stop_event.set()
            elapsed = time.monotonic() - self._t_begin   # the time the devices had, not the shutdown's
            self._ignore_signals(old)
            self._shut_down()
            status, reason = self._final_status(status, reason, elapsed)
            sys.setswitchinterval(switch)
            _restore_policy(policy)
            gc.unfreeze()
            self._write_final(status, reason, elapsed, t0)
            board.stop()
            for sig, handler in old.items():
                signal.signal(sig, handler)
        return status

    def _open_streams(self) -> None:
        """The folder and one appending writer per stream; a failure is said in run.json where it can be."""
        self.folder.mkdir(parents=True, exist_ok=True)
        self._start_utc = utc_now()
        self.writers = {}
        try:
            for d in self.devices:
                for stream in d.streams():
                    self.writers[stream] = w = StreamWriter(self.folder / stream, d.columns)
                    w.tally = Tally(stream, d.expected_hz, d.columns)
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

    def _runner(self, dev: Device) -> None:
        """One device's thread: its loop until the stop, and what ended it."""
        stop, drive = self.stop_event, self._drive
        got = raise_priority()    # a deadline thread: SCHED_RR where the system allows it
        self._priority.setdefault(dev.state.name, got)
        dev.state.status = "recording"
        try:
            dev.loop(stop, self._clock, self.writers[dev.stream].write)
            dev.state.status = "stopped"
        except StorageError as exc:
            dev.state.status = "stopped"
            self._storage.append(str(exc))
            stop.set()      # the drive wakes on this and stops the motors at once
        except Exception as exc:  # noqa: BLE001 - a device failing must not stop the others
            dev.state.status = "lost"
            dev.state.reason = f"{type(exc).__name__}: {exc}"
            if drive is not None and dev is not drive and drive.moving:
                # a motion whose measurement is lost is stopped: it could not be analysed anyway
                self._lost.append(f"{dev.state.name} lost while the joints moved ({dev.state.reason})")
                stop.set()
                return
            print(f"\nolident record: {dev.state.name} lost at {self._clock(time.monotonic()):.1f} s: {exc}; "
                  "the other devices keep recording", file=sys.stderr)

    @staticmethod
    def _trap_signals() -> dict:
        """SIGTERM and SIGHUP end the run like Ctrl-C (in the main thread only); returns the old handlers."""
        def on_signal(signum, _frame):
            raise Stop(signal.Signals(signum).name)

        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGHUP):
                old[sig] = signal.signal(sig, on_signal)
        return old

    @staticmethod
    def _ignore_signals(old: dict) -> None:
        """A second Ctrl-C or SIGTERM must not cut the final run.json short (SIGINT joins ``old``)."""
        if old:
            old.setdefault(signal.SIGINT, signal.getsignal(signal.SIGINT))
            for sig in old:
                signal.signal(sig, signal.SIG_IGN)

    def _start_devices(self, switch: float) -> None:
        """run.json's first ``recording``, then one thread per device."""
        # no device thread may stall for the collector: the objects that exist now (numpy, scipy,
        # pandas, a notebook's or a test session's heap) leave its sight, so a full collection scans
        # only what the run allocates (one over a big heap took 40-100 ms: 10 laser periods)
        gc.freeze()
        if self._drive is not None:
            # the commanding thread waits at most 1 ms for the GIL (not 5)
            sys.setswitchinterval(min(switch, 0.001))
        self._reserve_space()
        self._write_run("recording")
        for d in self.devices:
            th = threading.Thread(target=self._runner, args=(d,), name=d.state.name, daemon=True)
            th.start()
            self._threads.append(th)

    def _supervise(self, duration_s: float | None, t0: float, board: StatusBoard) -> None:
        """Until the duration (or the driven motion's end) passes or something sets the stop: a
        heartbeat in run.json and the status board once a second."""
        drive, stop, storage = self._drive, self.stop_event, self._storage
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
                board.update(el, duration_s, self._board_rows(time.monotonic() - self._t_begin))

    def _shut_down(self) -> None:
        """Join the device threads, close the devices, then the streams."""
        for d, th in zip(self.devices, self._threads):
            # the drive stops the motors first, then drains its rows to the disk: give it the time
            th.join(30.0 if d is self._drive else 2.0)
        for d in self.devices:
            try:
                d.close()
            except Exception:  # noqa: BLE001 - closing a dead device may fail; the data is safe
                pass
        for w in self.writers.values():
            w.close()

    def _final_status(self, status: str | None, reason: str | None, elapsed: float) -> tuple[str, str | None]:
        """run.json's final status and reason (the module's docstring), from how the run ended:
        ``status`` and ``reason`` are the main thread's own (Ctrl-C, a signal, a failure) or None."""
        drive, storage, lost = self._drive, self._storage, self._lost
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
        return status, reason

    def _write_final(self, status: str, reason: str | None, elapsed: float, t0: float) -> None:
        try:
            self._write_run(status, elapsed, end_utc=utc_now(), reason=reason,
                            duration_s=round(time.monotonic() - t0, 3),
                            enough={"max_missing_fraction": MAX_MISSING_FRACTION, "max_empty_fraction": MAX_EMPTY_FRACTION,
                                    "max_gap_periods": MAX_GAP_PERIODS})
        except OSError as exc:
            print(f"\nolident record: cannot write {RUN_JSON} ({exc.strerror or exc}); the streams are "
                  "closed with every whole row", file=sys.stderr)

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
