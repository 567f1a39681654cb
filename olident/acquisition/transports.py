"""Byte transports the drivers read from. The WT901WIFI is the network *client*: it sends UDP (or
TCP) to the PC, so the PC listens (docs/hardware.md §1.2; default port 1399)."""
from __future__ import annotations

import socket
import time


class UdpListener:
    """Receive datagrams on host:port; each comes with its host receive time (time.monotonic()).

    On the bench bind "0.0.0.0" (the sensor's own hotspot sends to 192.168.4.2); tests bind 127.0.0.1.
    """

    def __init__(self, host: str = "0.0.0.0", port: int = 1399, timeout_s: float = 0.2):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)  # ride out bursts
        self.sock.bind((host, port))
        self.sock.settimeout(timeout_s)
        self.port = self.sock.getsockname()[1]

    def recv(self) -> tuple[float, bytes] | None:
        try:
            data = self.sock.recv(65536)
        except socket.timeout:
            return None
        return time.monotonic(), data

    def close(self) -> None:
        self.sock.close()


class TcpListener:
    """Accept the sensor's TCP connection (``TCPIP:ip,port`` mode) and read its byte stream."""

    def __init__(self, host: str = "0.0.0.0", port: int = 1399, timeout_s: float = 0.2):
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind((host, port))
        self.server.listen(1)
        self.server.settimeout(timeout_s)
        self.port = self.server.getsockname()[1]
        self.conn = None
        self.timeout = timeout_s

    def recv(self) -> tuple[float, bytes] | None:
        if self.conn is None:
            try:
                self.conn, _ = self.server.accept()
                self.conn.settimeout(self.timeout)
            except socket.timeout:
                return None
        try:
            data = self.conn.recv(65536)
        except socket.timeout:
            return None
        if not data:  # the sensor hung up: wait for it to come back
            self.conn.close()
            self.conn = None
            return None
        return time.monotonic(), data

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
        self.server.close()
