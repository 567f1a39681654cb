"""The simulated bench: the line as the identified SDOF (paper values by default) in the
free-vibration test — the weight hangs, settles, comes off at ``release_s`` — feeding fake devices
that emit the real bytes: a WT901WIFI sending UDP to 127.0.0.1, a Modbus RTU laser on a pty per
axis, and RMD motors on a python-can virtual bus. Noise, int16 quantisation (in the frame
encoding) and lost datagrams as on the real devices."""
from __future__ import annotations

import threading
import time
import uuid

import numpy as np

from ... import constants as C
from ...synthetic import G, Truth, sdof_free
from ..laser import LaserProfile
from .devices import ModbusLaser, RmdMotors, Wt901WifiSender


class TrajectoryMotion:
    """The bench during a trajectory trial: joints follow the plan from ``start_s`` on, the base
    sags and rings as the line answers the arm (newton forcing, docs/model.md §4), and pitches by
    ``pitch_rad_per_m`` per metre of the arm's centre-of-mass shift (a stand-in compliance)."""

    def __init__(self, cfg: dict, plan_t, plan_th2_deg, plan_th3_deg, start_s: float):
        from ...model import line as line_mod
        from ...model.params import Line

        geo = cfg.get("rig", {}).get("geometry", {})
        masses = cfg.get("rig", {}).get("masses", {})
        ln = cfg.get("line", {})
        self.g = {k: geo.get(k, d) for k, d in (("l1_m", C.PAPER_L1_M), ("l2_m", C.PAPER_L2_M), ("l3_m", C.PAPER_L3_M), ("l4_m", 0.05),
                                                 ("L1_m", 0.6), ("L2_m", 0.45), ("theta4_deg", 0.0),
                                                 ("theta4p_deg", -90.0))}
        self.m2, self.m3 = masses.get("m2_kg", C.PAPER_M2_KG), masses.get("m3_kg", C.PAPER_M3_KG)
        self.start = start_s
        self.pitch_gain = cfg.get("trajectory", {}).get("pitch_rad_per_m", 0.05)
        self.pt = np.asarray(plan_t, float)
        self.p2 = np.radians(plan_th2_deg)
        self.p3 = np.radians(plan_th3_deg)
        line = Line(ln.get("k_N_m", C.PAPER_K_N_M), ln.get("c_Ns_m", C.PAPER_C_NS_M), ln.get("mass_kg", C.PAPER_MASS_KG))
        # the line's answer to the arm, on a 1 kHz grid over the whole trial (the plan's own samples,
        # linearly interpolated, differentiated twice: a simulation input, not a measurement)
        self.grid = np.arange(0.0, self.pt[-1] + 5.0, 1e-3)
        th2, th3 = self.joint_angles_rad(self.grid + self.start)
        l2, l3 = self.g["l2_m"], self.g["l3_m"]
        y2 = l2 * np.sin(th2)
        y3 = y2 + l3 * np.sin(th2 + th3)
        acc = lambda y: np.gradient(np.gradient(y, 1e-3), 1e-3)  # noqa: E731
        f = -(self.m2 * acc(y2) + self.m3 * acc(y3))
        # relative to the ground-fixed frame of the lasers, whose desired path assumes an unloaded,
        # rigid line: the robot sits at the static sag −m0·g/k and moves about it
        sag = masses.get("m0_kg", C.PAPER_MASS_KG) * C.G / line.k
        self.base = -sag + line_mod.response(self.grid, f, line)
        x_com = self.m2 * l2 * np.cos(th2) + self.m3 * (l2 * np.cos(th2) + l3 * np.cos(th2 + th3))
        self.beta = self.pitch_gain * (x_com - x_com[0])

    def joint_angles_rad(self, t):
        tau = np.asarray(t, float) - self.start
        return np.interp(tau, self.pt, self.p2), np.interp(tau, self.pt, self.p3)

    def base_and_pitch(self, t):
        tau = np.asarray(t, float) - self.start
        return np.interp(tau, self.grid, self.base), np.interp(tau, self.grid, self.beta)

    def lasers_mm(self, t):
        """X2 and Y2 (mm) from docs/model.md §9 with the pivot moved by the base motion."""
        th2, th3 = self.joint_angles_rad(t)
        yb, b1 = self.base_and_pitch(t)
        g = self.g
        u = lambda a: np.array([np.cos(a), np.sin(a)])  # noqa: E731
        E = g["l1_m"] * u(b1) + g["l2_m"] * u(b1 + th2) + g["l3_m"] * u(b1 + th2 + th3) + np.array([0.0, yb])
        a = b1 + th2 + th3
        S1 = E + g["l4_m"] * u(a + np.radians(g["theta4_deg"]))
        S2 = E + g["l4_m"] * u(a + np.radians(g["theta4p_deg"]))
        return 1e3 * (g["L1_m"] - S1[0]), 1e3 * (g["L2_m"] - S2[1])


class SimRig:
    def __init__(self, cfg: dict, imu_port: int, seed: int | None = None, trajectory: TrajectoryMotion | None = None):
        self.trajectory = trajectory
        # a fresh noise realisation per run unless the profile pins one ([noise] seed): repeated
        # runs must be independent repeats
        if seed is None:
            seed = cfg.get("noise", {}).get("seed")
        if seed is None:
            import secrets
            seed = secrets.randbits(32)
        self.seed = int(seed)
        line = cfg.get("line", {})
        test = cfg.get("free_vibration", {})
        self.truth = Truth(line.get("mass_kg", C.PAPER_MASS_KG), line.get("k_N_m", C.PAPER_K_N_M), line.get("c_Ns_m", C.PAPER_C_NS_M))
        self.release_s = test.get("release_s", 1.0)
        self.x0 = test.get("x0_m", 0.003)
        self.t0 = time.monotonic()
        self._rngs = {k: np.random.default_rng([self.seed, i]) for i, k in enumerate(("imu", "lx", "ly"))}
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
        if self.trajectory is not None:
            angle = lambda j: (lambda: float(np.degrees(  # noqa: E731
                self.trajectory.joint_angles_rad(time.monotonic() - self.t0)[j])))
            self.motors = RmdMotors(self.can_channel, {1: angle(0), 2: angle(1)})
        else:
            self.motors = RmdMotors(self.can_channel, {1: lambda: 40.0, 2: lambda: -50.0})

    def displacement(self, t: float) -> float:
        """Line position (m, up positive) about its unloaded equilibrium: held −x0, then the decay."""
        tr = t - self.release_s
        if tr < 0:
            return -self.x0
        x, _, _ = sdof_free(np.array([tr]), self.truth, -self.x0)
        return float(x[0])

    def _imu_sample(self, t: float):
        if self.trajectory is not None:  # on the forearm: gravity seen through the pitch β1
            _, b1 = self.trajectory.base_and_pitch(t)
            with self._lock:
                n = self._rngs["imu"].normal(0, self.acc_sd, 3)
            return ((-np.sin(b1) + n[0], n[1], np.cos(b1) + n[2]), (0.0, 0.0, 0.0),
                    (0.0, float(np.degrees(b1)), 0.0))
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
        if self.trajectory is not None:
            x2, y2 = self.trajectory.lasers_mm(t)
            return round(float(x2 if axis == "laser_x" else y2) + n, 2)
        move = 1e3 * self.displacement(t) if axis == "laser_y" else 0.0
        return round(base - move + n, 2)  # the laser looks down at the line: up is closer

    def stop(self) -> None:
        self.imu.stop()
        for dev in self.lasers.values():
            dev.stop()
        self.motors.stop()
