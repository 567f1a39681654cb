"""Writing a Recording's streams: one CSV per stream written with os.write straight from its rows (fsync'd on close), a thread that takes rows off a device's own thread, and the errors that mean the disk cannot take more."""
from __future__ import annotations

import errno
import os
import queue
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

from olident.common.realtime import raise_priority

STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO, errno.EFBIG}


class StorageError(OSError):
    """Writing the Recording failed (disk full, read-only, I/O error): the run cannot go on."""

    def __str__(self) -> str:   # the message alone, without OSError's "[Errno N]"
        return self.strerror or super().__str__()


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
        self.tally = None        # io/coverage.Tally, set by the recorder: the rule "enough" row by row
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
            if self.tally is not None:
                self.tally.add(row)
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
        # it takes the GIL for every item: at a normal priority, preempted by other work, it would hold
        # up the real-time device threads waiting for the GIL (a priority inversion)
        raise_priority()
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


def cut_to_whole_rows(path: Path, block: int = 65536) -> int:
    """Cut a text file back to the end of its last whole row (its last newline); bytes cut returned.

    For files written by a library's buffered writer (python-can's can.csv): a flush that failed on a
    full disk leaves part of a row at the end. Reads only the file's tail, block by block.
    """
    try:
        with open(path, "r+b") as fh:
            end = pos = fh.seek(0, os.SEEK_END)
            while pos > 0:
                start = max(0, pos - block)
                fh.seek(start)
                i = fh.read(pos - start).rfind(b"\n")
                if i >= 0:
                    keep = start + i + 1
                    break
                pos = start
            else:
                keep = 0
            if keep < end:
                fh.truncate(keep)
            return end - keep
    except OSError:   # a file we cannot even open: nothing more to keep whole
        return 0
