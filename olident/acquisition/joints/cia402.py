"""CiA-402 drives in cyclic synchronous position (CSP) mode, through the ``canopen`` package.

olident configures each drive over SDO and then talks to it only with PDOs and SYNC:

- NMT pre-operational; SDO: modes of operation 0x6060 = 8 (CSP), interpolation time period
  0x60C2 = the command period, quick-stop option 0x605A = 6 (stop on the quick-stop ramp and stay
  in *quick stop active*, so the drive holds) and abort-connection option 0x6007 = 3 (quick stop)
  where the drive has them;
- RPDO1 = controlword 0x6040 + target position 0x607A, synchronous (applied at the next SYNC), its
  event timer (0x1400:05) set to ``comm_timeout_ms``: CiA 301's deadline monitoring, the drive's own
  stop when the host goes quiet; TPDO1 = statusword 0x6041 + position actual value 0x6064, sent on
  every SYNC;
- NMT operational; target := actual position, then shutdown → switch on → enable operation (0x06,
  0x07, 0x0F) so that enabling never jumps;
- each period: RPDO1 (0x0F, target) then SYNC; the TPDO that answers the SYNC is the feedback;
- stop: RPDO1 with controlword 0x0002 (quick stop) and SYNC, to every drive back to back.

``object_dictionary()`` is the generic CiA-402 subset olident uses; a profile's ``eds`` names the
drive's own EDS file instead. The fake drives the tests use are ``sim.cia402.FakeDrives``.
"""
from __future__ import annotations

import threading
import time

import canopen

from olident.acquisition.joints.plan import JOINTS, DriveSettings, MotorsLost
from olident.protocols.cia402 import (
    CSP,
    CW_ENABLE,
    CW_QUICK_STOP,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    SW_FAULT,
    interpolation_period,
    object_dictionary,
)


def _map(pdo, cob_id: int, objects) -> object:
    pdo.clear()
    for index in objects:
        pdo.add_variable(index)
    pdo.cob_id, pdo.trans_type, pdo.enabled = cob_id, 1, True
    return pdo


class Cia402Joints:
    """The two joints as CiA-402 drives (node IDs from ``[joints] motors``), in CSP mode."""

    def __init__(self, bus, motors: dict, settings: DriveSettings, counts_per_rev: int = 4096, eds: str | None = None):
        self.s = settings
        self.cpr = int(counts_per_rev)
        self.net = canopen.Network(bus)
        self.nodes = {j: self.net.add_node(int(motors[j]), eds if eds else object_dictionary()) for j in JOINTS}
        self._lock = threading.Lock()
        self.latest: dict = {}
        self.faults: dict = {}
        self.sent = 0
        self.configured = False
        self.cancel = threading.Event()   # set when the run ends: the enabling wait gives up
        self.statusword: dict = {}
        self.stop_errors: dict = {}

    def listeners(self) -> list:
        return list(self.net.listeners)

    def describe(self, joint: str) -> str:
        return f"{joint} (CiA-402 node {self.nodes[joint].id})"

    def deg(self, counts: int) -> float:
        return 360.0 * counts / self.cpr

    def counts(self, deg: float) -> int:
        return int(round(deg * self.cpr / 360.0))

    def read_pose(self) -> dict:
        """Position actual value 0x6064 of each drive over SDO: nothing moves."""
        out = {}
        for j, node in self.nodes.items():
            try:
                out[j] = self.deg(int(node.sdo[0x6064].raw))
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                raise MotorsLost(f"{self.describe(j)} did not answer the SDO read of 0x6064 ({exc})") from None
        return out

    def _optional(self, node, index: int, value: int, done: dict, key: str) -> None:
        try:
            node.sdo[index].raw = value
            done.setdefault(key, []).append(node.id)
        except (canopen.SdoAbortedError, KeyError):
            done.setdefault(f"{key}_not_offered", []).append(node.id)

    def _on_tpdo(self, joint):
        def cb(pdo_map):
            sw = int(pdo_map[0x6041].raw)
            pos = int(pdo_map[0x6064].raw)
            with self._lock:
                self.latest[joint] = (time.monotonic(), self.deg(pos), True)
                self.statusword[joint] = sw
                if sw & SW_FAULT:
                    self.faults[joint] = sw
        return cb

    def arm(self) -> dict:
        done: dict = {}
        try:
            for j, node in self.nodes.items():
                node.nmt.state = "PRE-OPERATIONAL"
                node.sdo[0x6060].raw = CSP
                value, index = interpolation_period(self.s.period_s)   # checked with the profile
                node.sdo[0x60C2][1].raw = value
                node.sdo[0x60C2][2].raw = index
                self._optional(node, 0x605A, 6, done, "quick_stop_holds")
                self._optional(node, 0x6007, 3, done, "abort_connection_quick_stop")
                node.rpdo.read()
                node.tpdo.read()
                # both synchronous (type 1): RPDO1 applied at the next SYNC, TPDO1 sent on every SYNC
                rp = _map(node.rpdo[1], 0x200 + node.id, (0x6040, 0x607A))
                rp.event_timer = self.s.comm_timeout_ms   # 0 switches a previous run's deadline off
                tp = _map(node.tpdo[1], 0x180 + node.id, (0x6041, 0x6064))
                node.rpdo.save()
                node.tpdo.save()
                tp.add_callback(self._on_tpdo(j))
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
            raise MotorsLost(f"a drive refused or did not answer its configuration over SDO ({exc}); nothing was "
                             "moved") from None
        self.configured = True
        if self.cancel.is_set():   # Ctrl-C while configuring: never switch the drives on
            raise MotorsLost("the run ended while the drives were being configured; they were not enabled")
        pose = self.read_pose()
        for j, node in self.nodes.items():
            node.nmt.state = "OPERATIONAL"
            node.rpdo[1][0x607A].raw = self.counts(pose[j])
        for cw in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE):
            if self.cancel.is_set():
                raise MotorsLost("the run ended while the drives were being enabled")
            self._pdo(cw)
            time.sleep(0.01)
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline and not self.cancel.is_set():
            sws = {j: node.sdo[0x6041].raw for j, node in self.nodes.items()}
            if all(sw & 0x6F == 0x27 for sw in sws.values()):   # operation enabled
                break
            self._pdo(CW_ENABLE)
            time.sleep(0.02)
        else:
            raise MotorsLost(f"the drives did not reach 'operation enabled' (statuswords "
                             f"{', '.join(f'{j} 0x{sw:04X}' for j, sw in sws.items())}); nothing was moved")
        out = {"comm_timeout_ms": self.s.comm_timeout_ms or None, "comm_timeout_by": "RPDO1 event timer 0x1400:05"}
        out.update(done)
        return out

    def _pdo(self, controlword: int, targets: dict | None = None, joints=JOINTS) -> list:
        """RPDO1 to each of ``joints``, then one SYNC; a failure on one drive never keeps the frame from
        the other. Returns the joints whose RPDO could not be sent; raises if the SYNC could not."""
        failed = []
        for j in joints:
            rp = self.nodes[j].rpdo[1]
            try:
                rp[0x6040].raw = controlword
                if targets is not None:
                    rp[0x607A].raw = self.counts(targets[j])
                rp.transmit()
                self.sent += 1
            except Exception as exc:  # noqa: BLE001
                failed.append(j)
                self.stop_errors[j] = f"{type(exc).__name__}: {exc}"
        self.net.sync.transmit()
        self.sent += 1
        return failed

    def take(self) -> dict:
        with self._lock:
            if self.faults:
                j, sw = next(iter(self.faults.items()))
                raise MotorsLost(f"{self.describe(j)} reports a fault (statusword 0x{sw:04X})")
            out = dict(self.latest)
            for j, (t, a, _) in list(self.latest.items()):
                self.latest[j] = (t, a, False)
        return out

    def command(self, targets: dict, speeds: dict) -> None:
        # CSP has no per-command speed limit: the plan check and the drive's own limits bound it
        failed = self._pdo(CW_ENABLE, targets)
        if failed:
            raise MotorsLost(f"RPDO1 could not be sent to {', '.join(self.describe(j) for j in failed)} "
                             f"({'; '.join(self.stop_errors[j] for j in failed)})")

    def stop(self) -> list:
        """Quick stop (controlword 0x0002) in RPDO1 to every drive, then SYNC to apply it; each part
        tried three times. Returns the joints it could not be sent to."""
        if not self.configured:
            return []
        self.stop_errors = {}
        left = list(JOINTS)
        for _ in range(3):
            try:
                left = self._pdo(CW_QUICK_STOP, joints=left) if left else []
                if not left:
                    return []
            except Exception as exc:  # noqa: BLE001 - the SYNC: send it all again
                self.stop_errors["sync"] = f"{type(exc).__name__}: {exc}"
            time.sleep(0.001)
        return left

    def stop_unconfirmed(self) -> list:
        """The drives whose TPDO1 statusword does not show *quick stop active* (or a power stage that is
        off) within 50 ms, SYNCs and the stop sent again in between."""
        if not self.configured:
            return []
        deadline = time.monotonic() + 0.05
        left = list(JOINTS)
        while left and time.monotonic() < deadline:
            time.sleep(0.01)
            with self._lock:
                left = [j for j in left if (self.statusword.get(j, 0x27) & 0x6F) not in (0x07,)
                        and (self.statusword.get(j, 0x27) & 0x4F) != 0x40]
            if left:
                try:
                    self._pdo(CW_QUICK_STOP, joints=left)
                except Exception:  # noqa: BLE001
                    pass
        return left

    def finish(self, keep_protection=()) -> dict:
        out = {"end": self.s.end}
        if not self.configured:
            return out
        if self.s.end == "off":
            self._pdo(CW_SHUTDOWN)
        for j, node in self.nodes.items():   # the deadline the profile wants left in the drives
            if j in keep_protection:
                out.setdefault("protection_kept", []).append(j)
                continue
            try:
                node.sdo[0x1400][5].raw = self.s.comm_timeout_after_ms
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                out.setdefault("not_confirmed", []).append(f"{j}: {exc}")
        out["comm_timeout_after_ms"] = self.s.comm_timeout_after_ms
        return out

