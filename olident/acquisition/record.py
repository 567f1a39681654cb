"""Recording a bench run: a rig profile's devices (or the simulated rig) into one Recording folder.

``record`` is what ``olident record`` calls: it builds the profile's devices, starts the
simulated rig when the profile says so, runs the recorder until the duration is up (or Ctrl-C) and
returns the Recording with its status. The Recording format is in docs/formats.md.
"""
from __future__ import annotations

import html
import json
import math
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from olident import constants as C
from olident import rigs
from olident.acquisition.devices.can_joints import CanBus, JointFrames, JointsCan
from olident.acquisition.devices.imu import ImuStream, SerialPort
from olident.acquisition.devices.laser import LaserPoll
from olident.acquisition.joints.drive import JointsDrive
from olident.acquisition.joints.plan import DriveSettings, check_plan
from olident.acquisition.joints.schedule import Schedule
from olident.acquisition.recorder import Recorder
from olident.acquisition.storage import StorageError
from olident.choices import EXPERIMENTS  # noqa: F401 - their home is olident.choices; re-exported here
from olident.common.checks import positive
from olident.common.deprecation import RenamedReport
from olident.common.jsonsafe import json_text, plain
from olident.errors import InputError, ParameterError, RecordError
from olident.io.recording import (
    CAN_CSV,
    DESIRED_COLUMNS,
    DESIRED_CSV,
    PLAN_COLUMNS,
    PLAN_CSV,
    RUN_JSON,
    STREAMS,
    count_rows,
    read_signal,
    write_csv,
)
from olident.io.schemas import RECORDED_RUN, loaded
from olident.model.trajectory import plan_motion_end
from olident.protocols.modbus_laser import LaserProfile
from olident.sim.process import RigProcess


PLAN_MAX_ROWS = 1_000_000


def read_plan(path: Path):
    """A plan's (t_s, θ2°, θ3°): every cell present, both columns on the same rows. A plan is what the
    motors will be told, so an empty, NaN or infinite cell is refused, never dropped."""
    path = Path(path)
    if path.is_dir():
        raise RecordError(f"plan: {path} is a folder; give the plan's CSV file (a Recording's plan is its plan.csv)")
    try:
        rows = count_rows(path, stop_after=PLAN_MAX_ROWS) if path.is_file() else 0
        if rows > PLAN_MAX_ROWS:   # counted, streamed, before it is parsed: no plan a bench drives is this long
            raise RecordError(f"plan: {path} holds more than {PLAN_MAX_ROWS:,} rows; a plan that long "
                              "(about 3 h at 100 Hz) is not one olident streams to the motors: split it")
        a = read_signal(path, time="t_s", signal="theta2_deg")
        b = read_signal(path, time="t_s", signal="theta3_deg")
    except InputError as exc:
        raise RecordError(f"plan: {exc}") from None
    dropped = [w for w in (*a.warnings, *b.warnings) if "dropped" in w]
    if dropped or not np.array_equal(a.t, b.t):
        raise RecordError(f"plan: {dropped[0] if dropped else f'{path}: theta2_deg and theta3_deg differ in rows'}; "
                          "a plan must have every cell: fill or remove those rows")
    return a.t, a.y, b.y


@dataclass(frozen=True)
class TrajectoryInput:
    """A trajectory trial's plan and the original plan its desired path comes from (read, not yet written)."""
    plan_path: Path
    desired_path: Path
    plan: tuple          # (t_s, θ2°, θ3°)
    desired: tuple       # (t_s, θ2°, θ3°) of the original plan

    @property
    def motion_s(self) -> float:
        """Where the plan stops changing, on its t_s (which counts from the plan's start)."""
        return plan_motion_end(*self.plan)


def read_trajectory(plan, desired_from) -> TrajectoryInput:
    if plan is None:
        raise RecordError("a trajectory experiment needs a plan (plan=PLAN.csv, e.g. from `olident simulate --out`)")
    plan = Path(plan)
    src = Path(desired_from) if desired_from else (plan.parent / "original.csv")
    if not src.exists():
        src = plan
    return TrajectoryInput(plan, src, read_plan(plan), read_plan(src))


def trajectory_files(out: Path, cfg: dict, traj: TrajectoryInput, strategy, plan_start_s, stage=None) -> dict:
    """plan.csv and desired.csv into the Recording (docs/formats.md; under ``.part`` names through
    ``stage`` until the run starts); returns run.json's experiment."""
    import numpy as np


    t, th2, th3 = traj.plan
    dt_, d2, d3 = traj.desired
    geo = cfg.get("rig", {}).get("geometry", {})
    l1, l2, l3 = geo.get("l1_m", C.PAPER_L1_M), geo.get("l2_m", C.PAPER_L2_M), geo.get("l3_m", C.PAPER_L3_M)
    r2, r3 = np.radians(d2), np.radians(d3)
    # docs/model.md §9: the ideal rigid path of the original plan with a level, unmoving base
    x = l1 + l2 * np.cos(r2) + l3 * np.cos(r2 + r3)
    y = l2 * np.sin(r2) + l3 * np.sin(r2 + r3)
    where = (lambda name: stage.part(name)) if stage is not None else (lambda name: out / name)  # noqa: E731
    write_csv(where(PLAN_CSV), dict(zip(PLAN_COLUMNS, (t, th2, th3))))
    write_csv(where(DESIRED_CSV), dict(zip(DESIRED_COLUMNS, (dt_, 1e3 * x, 1e3 * y))))
    return {"kind": "trajectory", "strategy": strategy or traj.plan_path.stem, "plan": PLAN_CSV,
            "desired": DESIRED_CSV, "plan_start_s": plan_start_s, "plan_source": str(traj.plan_path),
            "desired_source": str(traj.desired_path)}


def dry_run_profile(cfg: dict) -> dict:
    """The simulated rig with this profile's joints limits, drive settings, motor IDs, geometry and
    masses: what ``--dry-run`` plays the plan on."""
    sim = rigs.load("sim")
    jc = cfg.get("joints") or {}
    joints = {**sim["joints"], **{k: jc[k] for k in ("drive", "limits", "motors") if k in jc}}
    rig = {**sim["rig"], **{k: cfg["rig"][k] for k in ("geometry", "masses") if k in cfg.get("rig", {})},
           "name": f"{cfg.get('rig', {}).get('name', cfg['_source'])}: dry run on the simulated rig"}
    return {**sim, "rig": rig, "joints": joints, "_source": f"{cfg['_source']} (dry run on the simulated rig)"}


def build_devices(cfg: dict, folder: Path, drive=None, trajectory: bool = False, start_deg=None):
    """Devices of the profile, with the simulated rig started when the profile says so.

    ``drive``: DriveSettings when olident drives the joints (the joints device is then a JointsDrive).
    ``trajectory``: the simulated rig's arm and line follow its fake motors; ``start_deg`` is their pose.
    Whatever fails (a port that will not open, a Ctrl-C), everything opened before is closed, the
    simulated rig's process ended.
    """
    devices, held = [], {}
    try:
        return _build_devices(cfg, folder, drive, trajectory, start_deg, devices, held)
    except BaseException:
        _close(devices, held.get("sim"))
        raise


def _build_devices(cfg, folder, drive, trajectory, start_deg, devices, held):
    sim = None
    imu = cfg.get("imu")
    if imu:
        transport = imu.get("transport", "udp")
        bind, sensor = imu.get("bind", imu.get("host")), imu.get("sensor")
        simulated = bool(cfg.get("rig", {}).get("simulated"))
        if transport in ("udp", "tcp"):
            # on a shared network only the sensor's own data may land in the recording
            if bind is None:
                raise RecordError("[imu] bind: give this computer's address on the sensor's network (e.g. "
                                  "\"192.168.4.2\" on the WT901WIFI's hotspot); \"0.0.0.0\" listens on every "
                                  "interface, only when you say so")
            if sensor is None and not simulated:
                raise RecordError("[imu] sensor: give the sensor's IP address (its hotspot's is 192.168.4.1): "
                                  "datagrams from any other address are dropped")
            import ipaddress
            for key, v in (("sensor", sensor), ("bind", bind)):
                try:
                    if v is not None and v != "":
                        ipaddress.ip_address(v)
                except ValueError:
                    raise RecordError(f"[imu] {key} = {v!r} is not an IP address (datagrams carry addresses, "
                                      "not names: give e.g. \"192.168.4.1\")") from None
        try:
            port = SerialPort(imu.get("device"), int(imu.get("baudrate", 115200)))
            devices.append(ImuStream("imu", transport, imu.get("format", "wt901wifi"), bind, imu.get("port", 1399),
                                     sensor=sensor if not simulated else (sensor or "127.0.0.1"),
                                     device_id=imu.get("device_id"), serial=port))
        except (ValueError, OSError, OverflowError) as exc:
            raise RecordError(f"imu: {exc}") from None
        rate = imu.get("rate_hz")
        devices[-1].expected_hz = float(rate) if isinstance(rate, (int, float)) and rate > 0 else None
        if transport != "udp" and cfg.get("rig", {}).get("simulated"):
            raise RecordError("the simulated WT901WIFI sends UDP: set [imu] transport = \"udp\"")
    if cfg.get("rig", {}).get("simulated"):
        # the fake devices run in a process of their own, as a bench's devices are hardware of their own
        sim = held["sim"] = RigProcess(cfg, imu_port=devices[0].source.port if imu else 9, trajectory=trajectory,
                                       start_deg=start_deg)
    for axis in ("laser_x", "laser_y"):
        lc = cfg.get(axis)
        if not lc:
            continue
        fields = {k: v for k, v in lc.items() if k in LaserProfile.__dataclass_fields__ and k != "port"}
        port = sim.lasers[axis].port if sim and lc.get("port") == "sim" else lc["port"]
        try:
            profile = LaserProfile(port=port, **fields)
        except ValueError as exc:
            raise RecordError(f"[{axis}] {exc}") from None
        try:
            devices.append(LaserPoll(axis, profile))
        except OSError as exc:
            raise RecordError(f"{axis}: cannot open {port} ({exc})") from None
    jc = cfg.get("joints")
    if jc:
        bus = (CanBus(sim.can["interface"], sim.can["channel"], {"host": sim.can["host"], "port": sim.can["port"],
                                                                  "tcp_tune": True})
               if sim and jc.get("channel") == "sim" else CanBus.from_profile(jc))
        try:
            if drive is not None:
                devices.append(JointsDrive("joints", bus, jc, drive, folder))
            else:
                devices.append(JointsCan("joints", bus, dict(jc["motors"]),
                                         float(jc.get("rate_hz", 100)), folder, protocol=jc.get("protocol", "rmd"),
                                         frames=JointFrames.from_profile(jc)))
        except (OSError, can.CanError, ValueError) as exc:
            raise RecordError(f"joints: cannot open the CAN bus {bus} ({exc})") from None
    if not devices:
        raise RecordError(f"{cfg.get('_source', 'the rig profile')}: names no device ([imu], [laser_x], [laser_y] "
                          "or [joints]): nothing to record")
    return devices, sim


def _close(devices, sim) -> None:
    for d in devices:
        try:
            d.close()
        except Exception:  # noqa: BLE001 - closing after a refusal; nothing was recorded
            pass
    if sim:
        sim.stop()


@dataclass(frozen=True)
class RecordedRun(RenamedReport):
    """A finished recording: what ``record`` returns.

    Attributes
    ----------
    folder : Path
        The Recording folder.
    status : str
        ``complete``, ``interrupted`` (Ctrl-C) or why the run ended early.
    run : dict
        The Recording's run.json as written at the end.
    """
    folder: Path
    status: str
    run: dict

    def summary(self) -> dict:
        """run.json, the ``olident.recording/1`` document."""
        return dict(self.run)

    def to_json(self, indent: int | None = None) -> str:
        """The run as JSON text, read back by ``from_json``.

        Returns
        -------
        str
            ``{"schema": "olident.recorded-run/1", "folder": str, "status": str, "run": dict}``:
            ``run`` is the Recording's run.json (``summary()``) as it was returned.
        """
        # plain(): a non-finite number a run.json may hold is written as null, as olident writes JSON
        return json_text({"schema": RECORDED_RUN, "folder": str(self.folder), "status": self.status,
                          "run": plain(self.run)}, indent)

    @classmethod
    def from_json(cls, doc: dict | str) -> RecordedRun:
        """The RecordedRun a ``to_json`` document describes.

        Parameters
        ----------
        doc : dict or str
            The document (or its JSON text), as ``to_json`` made it.

        Returns
        -------
        RecordedRun

        Raises
        ------
        RecordError
            ``doc`` is not valid JSON, not an ``olident.recorded-run/1`` document, or lacks its fields.
        """
        if isinstance(doc, (str, bytes)):
            try:
                doc = json.loads(doc)
            except (ValueError, RecursionError) as exc:
                raise RecordError(f"a recorded run: not valid JSON ({exc})") from None
        if not isinstance(doc, dict):
            raise RecordError(f"a recorded run must be a JSON object with schema {RECORDED_RUN!r}, "
                              f"not {type(doc).__name__}")
        if doc.get("schema") != RECORDED_RUN:
            raise RecordError(f"not a recorded run: schema is {doc.get('schema')!r}, expected {RECORDED_RUN!r} "
                              "(what RecordedRun.to_json writes)")
        bad = [k for k, kind in (("folder", str), ("status", str), ("run", dict)) if not isinstance(doc.get(k), kind)]
        if bad:
            raise RecordError(f"a {RECORDED_RUN} document needs {', '.join(bad)} "
                              "(folder and status as text, run as an object)")
        return loaded(lambda: cls(Path(doc["folder"]), doc["status"], dict(doc["run"])), RecordError, "RecordedRun",
                      RECORDED_RUN)

    def text_report(self) -> str:
        """What was recorded, stream by stream.

        Returns
        -------
        str
            One line for the folder and status, one per stream with its rows.
        """
        lines = [f"olident record — {self.folder}: {self.status}"]
        for name, st in (self.run.get("streams") or {}).items():
            if isinstance(st, dict):
                lines.append(f"  {name:<12} {st.get('rows', '?')} rows" +
                             (f", {st['rate_hz']:.4g} Hz" if isinstance(st.get("rate_hz"), (int, float)) else "") +
                             (f", {st['errors']} errors" if st.get("errors") else ""))
        return "\n".join(lines)

    def plot(self, ax=None, signal: str | None = None):
        """The recorded signal (default: the IMU's vertical axis, else the first laser) against time.

        Returns
        -------
        matplotlib.figure.Figure
        """
        return read_signal(self.folder, signal=signal).plot(ax)

    def _repr_html_(self) -> str:
        return "<pre>" + html.escape(self.text_report()) + "</pre>"


MAX_RECORD_S = 366 * 86400.0   # longer is a typo, not a plan: without a duration it records until stopped


def record(out: str | Path, *, rig: str | Path = "sim", experiment: str = "free-vibration",
           duration_s: float | None = None, plan: str | Path | None = None, desired_from: str | Path | None = None,
           strategy: str | None = None, plan_start_s: float = 1.0, load_kg: float | None = None,
           sag_m: float | None = None, operator: str | None = None, notes: str | None = None,
           force: bool = False, drive: bool = False, confirm=None, dry_run: bool = False) -> RecordedRun:
    """Record every device of a rig profile into one Recording folder.

    Parameters
    ----------
    out : path
        The Recording folder to create (it must be new or empty unless ``force``).
    rig : str or path
        A bundled profile (``"sim"``: the simulated bench, no hardware; ``"bench-2m"``) or a TOML file.
    experiment : {"free-vibration", "trajectory"}
    duration_s : float, optional
        Stop after this many seconds [s]; default: until interrupted (Ctrl-C).
    plan : path, optional
        Trajectory: the commanded plan (``t_s``, ``theta2_deg``, ``theta3_deg``).
    desired_from : path, optional
        Trajectory: the original plan whose rigid path is the desired one (default ``original.csv``
        beside the plan, else the plan itself).
    strategy : str, optional
        Trajectory: the strategy's name (default the plan file's stem).
    plan_start_s : float
        Trajectory: when the plan starts on the recording's clock [s].
    load_kg, sag_m : float, optional
        Free vibration: the test weight [kg] (default the rig's m0) and its static mid-span sag [m].
    operator, notes : str, optional
        Who ran the test and what to remember about it; kept in run.json and shown by the report.
    force : bool
        Write into a folder that is not empty.
    drive : bool
        Trajectory on a real rig: olident drives the joints along the plan (docs/driving.md). The
        plan is checked against ``[joints.limits]`` before anything opens, the start pose the motors
        report before anything moves. A simulated rig always drives its (fake) motors this way.
    confirm : True or callable, optional
        Driving a real rig needs it: ``True`` (the CLI's ``--yes``) or ``confirm(summary) -> bool``,
        asked after every check passed and before the first command.
    dry_run : bool
        Check everything against this profile, then play the plan on the simulated rig instead.

    Returns
    -------
    RecordedRun
    """

    if experiment not in EXPERIMENTS:
        raise ParameterError(f"experiment must be one of {', '.join(EXPERIMENTS)}, not {experiment!r}")
    for name, v in (("duration_s", duration_s), ("load_kg", load_kg), ("sag_m", sag_m)):
        positive(name, v)
    for name, v, most in (("operator", operator, 200), ("notes", notes, 4000)):
        if v is not None and not (isinstance(v, str) and len(v) <= most
                                  and all(c.isprintable() or c in "\n\t" for c in v)):
            raise ParameterError(f"{name} must be printable text of at most {most} characters")
    if duration_s is not None and duration_s > MAX_RECORD_S:
        raise ParameterError(f"duration_s must be at most {MAX_RECORD_S:.0f} s (a year), not {duration_s:.4g}; "
                             "leave it out to record until Ctrl-C")
    if not (isinstance(plan_start_s, (int, float)) and math.isfinite(plan_start_s) and plan_start_s >= 0):
        raise ParameterError(f"plan_start_s must be a finite time of 0 s or more, not {plan_start_s!r}")
    if (drive or dry_run) and experiment != "trajectory":
        raise ParameterError("drive and dry_run move the joints along a plan: they need experiment='trajectory'")
    cfg = rigs.load(rig)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RecordError(f"{out} exists and is not a folder")
    # a lock file alone is what a recorder killed in its first instants leaves: not a reason to refuse
    # (a live recorder still holds its lock, and _lock below refuses the folder then)
    if out.exists() and any(p.name not in LEFT_BY_A_DEAD_RUN for p in out.iterdir()) and not force:
        raise RecordError(f"{out} is not empty; choose a new folder (or force=True)")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    had_lock = (out / LOCK_FILE).exists()
    lock = _lock(out)   # held until the run ends: a second recorder into this folder is refused
    stage = Staging(out, force)
    try:
        req = RecordRequest(experiment, duration_s, plan, desired_from, strategy, plan_start_s, load_kg, sag_m,
                            {k: v for k, v in (("operator", operator), ("notes", notes)) if v is not None},
                            drive, confirm, dry_run)
        return _record(out, cfg, req, stage)
    except BaseException:
        if not stage.recording:   # refused before recording: leave the folder as it was found
            stage.undo()
            if not had_lock:
                try:
                    (out / LOCK_FILE).unlink()
                except OSError:
                    pass
            if created:
                try:
                    out.rmdir()
                except OSError:
                    pass
        raise
    finally:
        os.close(lock)


class Staging:
    """What a run puts into its folder before it knows it will record: the plan's files under a
    ``.part`` name, and (with ``force``) the previous run's can.csv set aside. ``commit`` makes them
    this run's and removes the previous run's streams; ``undo`` puts the folder back as it was."""

    def __init__(self, out: Path, force: bool):
        self.out, self.force, self.recording = out, force, False
        self.parts: list = []
        self.aside = None

    def part(self, name: str) -> Path:
        p = self.out / (name + ".part")
        self.parts.append((p, self.out / name))
        return p

    def set_can_log_aside(self) -> None:
        f = self.out / CAN_CSV
        if f.is_file():
            self.aside = self.out / (CAN_CSV + ".previous")
            os.replace(f, self.aside)

    def commit(self) -> None:
        if self.force:           # a previous run's streams must not pass for this run's
            for name in (*STREAMS, RUN_JSON):
                f = self.out / name
                if f.is_file() or f.is_symlink():
                    f.unlink()
        for part, final in self.parts:
            os.replace(part, final)
        if self.aside is not None:
            self.aside.unlink()
            self.aside = None
        self.recording = True

    def undo(self) -> None:
        for part, _ in self.parts:
            try:
                part.unlink()
            except OSError:
                pass
        if self.aside is not None:
            os.replace(self.aside, self.out / CAN_CSV)
        elif not self.force:
            try:
                (self.out / CAN_CSV).unlink()
            except OSError:
                pass

LOCK_FILE = ".olident-record.lock"
LEFT_BY_A_DEAD_RUN = {LOCK_FILE, ".run.json.reserve"}


def _lock(out: Path) -> int:
    import fcntl
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise RecordError(f"{out}: another recorder is writing into this folder; choose another one") from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


@dataclass(frozen=True)
class RecordRequest:
    """What ``record`` was asked for, once checked: everything about a run but its folder and profile.

    Parameters
    ----------
    experiment : {"free-vibration", "trajectory"}
    duration_s : float, optional
        Stop after this many seconds [s]; None: until interrupted.
    plan, desired_from : path, optional
        Trajectory: the commanded plan, and the original plan whose rigid path is the desired one.
    strategy : str, optional
        Trajectory: the strategy's name.
    plan_start_s : float
        Trajectory: when the plan starts on the recording's clock [s].
    load_kg, sag_m : float, optional
        Free vibration: the test weight [kg] and its static mid-span sag [m].
    about : dict
        ``operator`` and ``notes`` where given, kept in run.json.
    drive, confirm, dry_run
        As for ``record``.
    """

    experiment: str = "free-vibration"
    duration_s: float | None = None
    plan: str | Path | None = None
    desired_from: str | Path | None = None
    strategy: str | None = None
    plan_start_s: float = 1.0
    load_kg: float | None = None
    sag_m: float | None = None
    about: dict = field(default_factory=dict)
    drive: bool = False
    confirm: object = None
    dry_run: bool = False


def _record(out, cfg, req: RecordRequest, stage=None) -> RecordedRun:
    masses = cfg.get("rig", {}).get("masses", {})
    cfg, traj, settings, start_deg = _plan_and_settings(cfg, req)
    simulated = bool(cfg.get("rig", {}).get("simulated"))
    if settings is not None and simulated and not fakes_only(cfg):
        jc = cfg.get("joints") or {}
        raise RecordError(f"{cfg['_source']}: [rig] simulated = true, but [joints] names channel "
                          f"{jc.get('channel')!r} on {jc.get('interface', 'socketcan')!r}: a simulated rig drives only "
                          "its own fake motors (channel = \"sim\", interface = \"socketcand\", no host), without asking; for real "
                          "motors set simulated = false, and --drive asks before anything moves")
    if settings is not None and not simulated and threading.current_thread() is not threading.main_thread():
        raise RecordError("driving real motors must run in the main thread: only there do Ctrl-C and SIGTERM reach "
                          "the recorder, which stops the motors (run olident.record in the main thread, or use "
                          "dry_run)")
    rig_cfg = cfg.get("rig", {})
    # the plan's files first (a 10^7-row plan takes a while): after the confirmation nothing slow is left
    stage = stage or Staging(out, False)
    exp = (trajectory_files(out, cfg, traj, req.strategy, req.plan_start_s, stage) if traj is not None else
           {"kind": "free-vibration", "load_kg": req.load_kg or masses.get("m0_kg"), "sag_m": req.sag_m})
    stage.set_can_log_aside()
    devices, sim = build_devices(cfg, out, settings, trajectory=traj is not None, start_deg=start_deg)
    summary = None
    try:
        if settings is not None:
            schedule = _schedule(devices, traj, settings, req.plan_start_s, req.duration_s)
            summary = _summary(schedule, cfg)
            if not simulated:
                _confirmed(req.confirm, summary)
            exp.update({"driven": True, "plan_start_s": round(schedule.plan_start_s, 6)})
            if req.dry_run:
                exp["dry_run"] = True
    except BaseException:
        _close(devices, sim)
        raise
    info = {"rig": {"profile": cfg["_source"], **rig_cfg,
                    "devices": {k: cfg[k] for k in ("imu", "laser_x", "laser_y", "joints") if k in cfg}},
            "experiment": exp, **req.about}
    if settings is not None:
        info["drive_settings"] = settings.summary()
        info["drive_summary"] = summary.splitlines()   # what was shown (and confirmed) before anything moved
    if sim:
        info["simulation"] = {k: cfg.get(k) for k in ("line", "free_vibration", "noise", "trajectory")}
    try:
        stage.commit()
    except BaseException:
        _close(devices, sim)
        raise
    try:
        status = Recorder(out, devices, info).run(req.duration_s, t0=sim.t0 if sim else None)
    except StorageError as exc:
        raise RecordError(str(exc)) from None
    finally:
        if sim:
            sim.stop()
    return RecordedRun(out, status, _amend_run_json(out, settings, sim, cfg.get("noise")))


def _plan_and_settings(cfg: dict, req: RecordRequest):
    """A trajectory's plan, read and checked against the drive settings before anything opens; for a
    dry run the simulated rig's profile replaces ``cfg``. Returns (cfg, traj, settings, start_deg)."""
    traj = settings = start_deg = None
    if req.experiment != "trajectory":
        return cfg, traj, settings, start_deg
    traj = read_trajectory(req.plan, req.desired_from)
    end = req.plan_start_s + traj.motion_s
    if req.duration_s is not None and req.duration_s < end:
        raise RecordError(f"duration_s {req.duration_s:g} s ends before the planned motion does ({req.plan_start_s:g} s "
                          f"+ {traj.motion_s:g} s): record at least {end:g} s")
    if req.drive or req.dry_run or cfg.get("rig", {}).get("simulated"):
        settings = DriveSettings.from_profile(cfg.get("joints"), cfg["_source"])
        pt, p2, p3 = traj.plan
        check_plan(pt, {"theta2": p2, "theta3": p3}, settings, f"{traj.plan_path.name}")   # nothing is open yet
    if req.dry_run:
        cfg = dry_run_profile(cfg)
        start_deg = (float(traj.plan[1][0]), float(traj.plan[2][0]))
        # the fakes speak RMD: the same limits and rate, the simulated rig's protocol and feedback
        settings = DriveSettings.from_profile(cfg["joints"], cfg["_source"])
    return cfg, traj, settings, start_deg


def _amend_run_json(out: Path, settings, sim, cfg_noise=None) -> dict:
    """run.json as the recorder wrote it, with what only this level knows: the plan's time origin as
    it was driven, and what a simulated rig's fakes delivered. Returns the document."""
    run_json = out / RUN_JSON
    doc = json.loads(run_json.read_text())
    changed = False
    drive_doc = doc.get("drive") or {}
    if settings is not None and isinstance(drive_doc.get("plan_start_s"), (int, float)):
        # the plan's time origin as it was driven (the ramp may have pushed it later)
        doc["experiment"]["plan_start_s"] = drive_doc["plan_start_s"]
        changed = True
    if sim:  # what the fakes delivered, so a reader can check that nothing delivered was lost
        got = sim.stop()
        link = (cfg_noise or {}).get("udp_drop_every", 0)
        doc["simulated_devices"] = {"imu_frames_sent": got.get("imu_frames_sent"),
                                    "imu_frames_dropped": got.get("imu_frames_dropped"),
                                    "link_drop_every": link, "motor_replies": got.get("motor_replies"),
                                    "noise_seed": sim.seed, "process_priority": sim.priority}
        changed = True
    if changed:
        tmp = out / (RUN_JSON + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2, ensure_ascii=False))
        os.replace(tmp, run_json)
    return doc


def _schedule(devices, traj, settings, plan_start_s, duration_s):
    """Read the start pose (read requests only) and plan the ramp; refuse what does not fit."""
    jd = next(d for d in devices if isinstance(d, JointsDrive))
    pose = jd.read_pose()
    pt, p2, p3 = traj.plan
    schedule = Schedule(pt, {"theta2": p2, "theta3": p3}, pose, settings, plan_start_s)
    end = schedule.plan_start_s + traj.motion_s
    if duration_s is not None and duration_s < end:
        raise RecordError(f"duration_s {duration_s:g} s ends before the driven motion does: the ramp from the start "
                          f"pose takes {schedule.ramp_s:.2f} s, so the plan starts at {schedule.plan_start_s:.2f} s and "
                          f"moves until {end:.2f} s; record at least {math.ceil(end * 10) / 10:g} s")
    jd.schedule = schedule
    return schedule


def fakes_only(cfg: dict) -> bool:
    """The profile's joints are the simulated rig's own fake motors (or it has none)."""
    jc = cfg.get("joints")
    # "virtual" is what profiles copied before the rig had its own process say
    return not jc or (jc.get("channel") == "sim" and jc.get("interface", "socketcan") in ("socketcand", "virtual")
                      and "host" not in jc)


def _summary(schedule, cfg) -> str:
    return (f"olident is about to move the joints of {cfg.get('rig', {}).get('name', cfg['_source'])}:\n"
            + schedule.describe())


def _confirmed(confirm, text: str) -> None:
    if confirm is True:
        return
    if callable(confirm):
        if confirm(text) is not True:    # True and nothing else: a stray "no" string must not move an arm
            raise RecordError("not confirmed: nothing was moved")
        return
    raise RecordError("driving the motors of a real rig needs a confirmation: confirm=True (the CLI's --yes) or a "
                      "function asked with the plan's summary; nothing was moved")
