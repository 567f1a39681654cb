"""What this computer can reach, to set a rig up: serial ports, CAN interfaces and WT901WIFI senders.

:func:`discover` lists serial ports (pyserial's ``list_ports``, with USB vendor and product IDs),
the CAN interfaces python-can detects, and, for a few seconds, the WT901WIFI sensors sending UDP to
the chosen port (address, device ID, frame rate). :func:`draft_profile` turns that into a rig
profile to edit, starting from the bundled ``bench-2m``.
"""
from __future__ import annotations

import html
import ipaddress
import re
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path

from olident import rigs
from olident.common.figures import new_figure
from olident.errors import ParameterError, ProfileError, shown
from olident.io.schemas import RIG_PROFILE, validate
from olident.protocols import witmotion

CAN_INTERFACES = ("socketcan", "pcan", "kvaser", "slcan")   # detection of others is slow or needs vendor drivers


@dataclass(frozen=True)
class Found:
    """What :func:`discover` found: what ``olident devices`` prints and ``--write-profile`` uses.

    Attributes
    ----------
    serial : list of dict
        ``device``, ``description``, ``vid``, ``pid``, ``serial_number`` per port.
    can : list of dict
        python-can's detected configurations (``interface``, ``channel``).
    imus : list of dict
        Per sender heard on UDP: ``address``, ``device_ids``, ``frames``, ``rate_hz``, ``other_bytes``.
    listened : dict
        Where and how long UDP was listened on (``bind``, ``port``, ``seconds``), or None.
    """
    serial: list
    can: list
    imus: list = field(default_factory=list)
    listened: dict | None = None

    def summary(self) -> dict:
        return {"serial": self.serial, "can": self.can, "imus": self.imus, "listened": self.listened}

    def report(self) -> str:
        lines = ["serial ports:"] + ([f"  {p['device']:<16} {p['description']}" +
                                      (f" (USB {p['vid']:04x}:{p['pid']:04x})" if p.get("vid") is not None else "")
                                      for p in self.serial] or ["  none"])
        lines += ["CAN interfaces:"] + ([f"  {c['interface']} {c['channel']}" for c in self.can] or ["  none found"])
        if self.listened:
            li = self.listened
            lines.append(f"WT901WIFI senders on UDP {li['bind']}:{li['port']} ({li['seconds']:g} s):")
            lines += [f"  {m['address']:<15} {', '.join(m['device_ids']) or 'no valid frame'}: {m['frames']} frames, "
                      f"{m['rate_hz']:.1f} Hz" + (f", {m['other_bytes']} other bytes" if m["other_bytes"] else "")
                      for m in self.imus] or ["  none heard"]
        return "\n".join(lines)

    def plot(self, ax=None):
        """Frames per second of each WT901WIFI sender heard (a bar chart). Returns a Figure."""
        fig = ax.figure if ax is not None else new_figure((6, 3))
        ax = ax if ax is not None else fig.subplots()
        ax.bar([m["address"] for m in self.imus], [m["rate_hz"] for m in self.imus])
        ax.set_ylabel("frames/s")
        ax.set_title("WT901WIFI senders heard", fontsize=10)
        return fig

    def _repr_html_(self) -> str:
        return "<pre>" + html.escape(self.report()) + "</pre>"


def serial_ports() -> list[dict]:
    from serial.tools import list_ports
    return [{"device": p.device, "description": p.description, "vid": p.vid, "pid": p.pid,
             "serial_number": p.serial_number} for p in sorted(list_ports.comports(), key=lambda p: p.device)]


def can_interfaces() -> list[dict]:
    import logging

    import can
    quiet = logging.getLogger("can")
    level = quiet.level
    quiet.setLevel(logging.ERROR)   # back-ends without their vendor library say so at length
    try:
        found = can.detect_available_configs(interfaces=list(CAN_INTERFACES))
    except Exception:  # noqa: BLE001 - a vendor back-end failing to probe means "none found" here
        found = []
    finally:
        quiet.setLevel(level)
    return [{"interface": c.get("interface"), "channel": c.get("channel")} for c in found]


def listen_wt901wifi(bind: str, port: int, seconds: float) -> list[dict]:
    """Per source address: the WT901WIFI frames heard in ``seconds`` on bind:port (UDP)."""
    if not (0 < seconds <= 60):
        raise ParameterError(f"listen_s must be between 0 and 60 seconds, not {seconds!r}")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((bind, port))
    except OSError as exc:
        sock.close()
        raise ParameterError(f"cannot listen on {bind}:{port} ({exc.strerror or exc})") from None
    sock.settimeout(0.1)
    senders: dict[str, dict] = {}
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            try:
                data, (addr, _) = sock.recvfrom(65536)
            except socket.timeout:
                continue
            s = senders.setdefault(addr, {"parser": witmotion.Wt901WifiParser(), "ids": set(), "frames": 0})
            for sample in s["parser"].feed(data, boundary=True):
                s["frames"] += 1
                s["ids"].add(sample.extra.get("device_id"))
    finally:
        sock.close()
    return [{"address": a, "device_ids": sorted(i for i in s["ids"] if i), "frames": s["frames"],
             "rate_hz": s["frames"] / seconds, "other_bytes": s["parser"].rejected_bytes}
            for a, s in sorted(senders.items())]


_HOST_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


def bind_address(bind) -> str:
    """``bind`` when it is an IPv4 address or a host name (RFC 1123: at most 253 characters, labels of
    letters, digits and hyphens); otherwise a ParameterError that quotes it short."""
    if isinstance(bind, str):
        try:
            version = ipaddress.ip_address(bind).version
        except ValueError:
            version = None
        if version == 6:
            raise ParameterError(f"bind: {bind} is an IPv6 address; the WT901WIFI sends over IPv4: give this "
                                 "computer's IPv4 address")
        if version == 4 or (0 < len(bind) <= 253
                            and all(_HOST_LABEL.fullmatch(x) for x in bind.rstrip(".").split("."))):
            return bind
    raise ParameterError(f"bind must be this computer's IP address or host name (such as 192.168.4.2), "
                         f"not {shown(bind)}")


def discover(*, listen_s: float = 3.0, bind: str = "0.0.0.0", port: int = 1399) -> Found:
    """List serial ports and CAN interfaces, and listen ``listen_s`` seconds for WT901WIFI senders.

    Parameters
    ----------
    listen_s : float
        Seconds to listen on UDP (0: do not listen).
    bind, port : str, int
        Where to listen: this computer's address on the sensor's network (every interface by
        default, for finding it) and the sensor's target port.

    Returns
    -------
    Found
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ParameterError(f"port must be a whole number 0–65535, not {port!r}")
    if not (isinstance(listen_s, (int, float)) and 0 <= listen_s <= 60):
        raise ParameterError(f"listen_s must be between 0 and 60 seconds, not {listen_s!r}")
    imus, listened = [], None
    bind = bind_address(bind)
    if listen_s:
        imus = listen_wt901wifi(bind, port, listen_s)
        listened = {"bind": bind, "port": port, "seconds": listen_s}
    return Found(serial_ports(), can_interfaces(), imus, listened)


def draft_profile(found: Found, dest: str | Path, *, overwrite: bool = False) -> Path:
    """A rig profile from what was found, on the bundled ``bench-2m`` (geometry and masses to measure).

    The first WT901WIFI heard becomes ``[imu]`` (its address, its device ID, its rate, and the
    listening address as ``bind``); USB serial ports become the lasers' ports in order; the first
    CAN interface the joints' channel. Everything else keeps bench-2m's values, to check.
    """
    dest = Path(dest)
    if dest.exists() and not overwrite:
        raise ProfileError(f"{dest} exists; choose another name or overwrite it")
    cfg = rigs.load("bench-2m")
    cfg["rig"]["name"] = "drafted by olident devices: check every value"
    heard = sorted((m for m in found.imus if m["frames"]), key=lambda m: -m["frames"])
    if heard:              # the sender with the most frames, not the first address in sort order
        m = heard[0]
        cfg["imu"].update({"sensor": m["address"], "rate_hz": round(m["rate_hz"]) or 200})
        if m["device_ids"]:
            cfg["imu"]["device_id"] = m["device_ids"][0]
        if found.listened and found.listened["bind"] not in ("0.0.0.0", ""):
            cfg["imu"]["bind"] = found.listened["bind"]
        if found.listened:
            cfg["imu"]["port"] = found.listened["port"]
    usb = [p["device"] for p in found.serial if p.get("vid") is not None]
    for axis, dev in zip(("laser_x", "laser_y"), usb):
        cfg[axis]["port"] = dev
    if found.can:
        cfg["joints"].update({"interface": found.can[0]["interface"], "channel": found.can[0]["channel"]})
    body = ("# drafted by `olident devices --write-profile`; geometry and masses are bench-2m's placeholders:\n"
            "# measure them. See docs/hardware.md §6.\n\n" + rigs.dump(cfg))
    import tomllib
    validate(tomllib.loads(body), RIG_PROFILE, str(dest), ProfileError)
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(body, encoding="utf-8")
    return dest
