"""The simulated bench: the line as the identified SDOF (paper values by default) in the
free-vibration test — the weight hangs, settles, comes off at ``release_s`` — feeding fake devices
that emit the real bytes: a WT901WIFI sending UDP to 127.0.0.1, a Modbus RTU laser on a pty per
axis, and RMD motors on a python-can virtual bus. Noise, int16 quantisation (in the frame
encoding) and lost datagrams as on the real devices."""
from __future__ import annotations

import math
import threading
import time
import uuid

import numpy as np

from ...synthetic import G, Truth, sdof_free
from ..laser import LaserProfile
from .devices import ModbusLaser, RmdMotors, Wt901WifiSender


class SimRig:
    def __init__(self, cfg: dict, imu_port: int, seed: int = 0):
        line = cfg.get("line", {})
        test = cfg.get("free_vibration", {})
        self.truth = Truth(line.get("mass_kg", 6.6), line.get("k_N_m", 6468.0), line.get("c_Ns_m", 12.54))
        self.release_s = test.get("release_s", 1.0)
        self.x0 = test.get("x0_m", 0.003)
        self.t0 = time.monotonic()
        self._rngs = {k: np.random.default_rng(seed + i) for i, k in enumerate(("imu", "lx", "ly"))}
        self._lock = threading.Lock()
        noise = cfg.get("noise", {})
        self.acc_sd = noise.get("acc_g", 0.008)
        self.laser_sd = noise.get("laser_mm", 0.02)
        self.imu = Wt901WifiSender(imu_port, self._imu_sample, rate_hz=cfg.get("imu", {}).get("rate_hz", 200.0),
                                   drop_every=noise.get("udp_drop_every", 0))
        self.lasers = {}
        for axis, base in (("laser_x", 100.0), ("laser_y", 104.0)):
            p = LaserProfile(port="", baudrate=cfg.get(axis, {}).get("baudrate", 115200))
            self.lasers[axis] = ModbusLaser(p, (lambda b=base, a=axis: self._laser_mm(a, b)))
        self.can_channel = f"olident-sim-{uuid.uuid4().hex[:8]}"
        self.motors = RmdMotors(self.can_channel, {1: lambda: 40.0, 2: lambda: -50.0})

    def displacement(self, t: float) -> float:
        """Line position (m, up positive) about its unloaded equilibrium: held −x0, then the decay."""
        tr = t - self.release_s
        if tr < 0:
            return -self.x0
        x, _, _ = sdof_free(np.array([tr]), self.truth, -self.x0)
        return float(x[0])

    def _imu_sample(self, t: float):
        tr = t - self.release_s
        acc = 0.0
        if tr >= 0:
            _, _, a = sdof_free(np.array([tr]), self.truth, -self.x0)
            acc = float(a[0]) / G
        with self._lock:
            n = self._rngs["imu"].normal(0, self.acc_sd, 3)
        return (n[0], n[1], 1.0 + acc + n[2]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)

    def _laser_mm(self, axis: str, base: float):
        t = time.monotonic() - self.t0
        with self._lock:
            n = self._rngs["lx" if axis == "laser_x" else "ly"].normal(0, self.laser_sd)
        move = 1e3 * self.displacement(t) if axis == "laser_y" else 0.0
        return round(base - move + n, 2)  # the laser looks down at the line: up is closer

    def stop(self) -> None:
        self.imu.stop()
        for dev in self.lasers.values():
            dev.stop()
        self.motors.stop()
