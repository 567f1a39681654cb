"""The sample records in other formats and layouts that ship in ``data/formats/``, written from the simulator.

    python -m olident.sim.sample_files data/formats

Each file is small and seeded (the same bytes on every run), and each is the file of one `--help`
example, so that those run as written after ``olident data --copy data``:

- ``daq-ms.csv``: a DAQ record, 1 kHz, time stamps in milliseconds in a column named ``time`` (so
  ``--time-unit ms`` is needed), an accelerometer's ``accel_g`` after a hammer tap, 50 Hz hum;
- ``decay.tdms``: NI TDMS, group ``Accel``, channel ``Z``, 2 kHz, the time base in the channel's
  ``wf_increment``/``wf_start_offset`` properties (no time channel);
- ``pluck.mat``: MATLAB v5, variables ``t`` [s] and ``acc`` [m/s²];
- ``monitor.csv``: a 10-minute monitoring log at 20 Hz, ``t_s, y_mm``, with four plucks of a
  2 Hz line (ζ = 0.01) for ``--events``;
- ``wt901wifi.bin`` and ``wt901-serial.bin``: raw byte captures of a WitMotion sensor for
  ``olident decode`` (3 s at 100 Hz of the line's free decay): the WT901WIFI's UDP payloads (54-byte
  frames, as ``nc -u -l 1399`` saves them) and the wired WT901's 11-byte 0x55 packets.
"""
from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np

from olident.io.recording import write_csv
from olident.protocols.witmotion import ACC_G, ANGLE_DEG, GYRO_DPS, encode_packet, encode_wifi_frame
from olident.sim.synthetic import daq_record


def daq_ms(folder: Path) -> Path:
    rec = daq_record(fs_hz=1000.0, duration_s=4.0, f_hz=6.0, zeta=0.02, lead_s=0.5, release="tap",
                     quantity="acceleration", amplitude=0.5, hum_hz=50.0, hum_rel=0.5, snr_db=35.0, seed=11)
    return write_csv(folder / "daq-ms.csv", {"time": rec.t * 1e3, "accel_g": rec.y}, float_format="%.7g")


def tdms(folder: Path) -> Path:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    fs = 2000.0
    rec = daq_record(fs_hz=fs, duration_s=3.0, f_hz=4.2, zeta=0.015, lead_s=0.4, quantity="acceleration",
                     amplitude=0.2, snr_db=40.0, seed=12)
    path = folder / "decay.tdms"
    with TdmsWriter(str(path)) as w:
        w.write_segment([RootObject({"title": "olident sample: a free decay"}), GroupObject("Accel"),
                         ChannelObject("Accel", "Z", rec.y.astype(np.float64),
                                       {"wf_increment": 1.0 / fs, "wf_start_offset": 0.0, "unit_string": "g"})])
    return path


def mat(folder: Path) -> Path:
    from scipy.io import savemat

    rec = daq_record(fs_hz=1000.0, duration_s=4.0, f_hz=3.5, zeta=0.03, lead_s=0.5, quantity="acceleration",
                     amplitude=2.0, snr_db=35.0, seed=13)
    path = folder / "pluck.mat"
    savemat(str(path), {"t": rec.t[:, None], "acc": rec.y[:, None]}, do_compression=True)
    # the header's first 116 bytes are free text that scipy stamps with the time of writing: a fixed
    # text instead, so that the file is the same on every run (readers look only at bytes 124-127)
    raw = bytearray(path.read_bytes())
    raw[:116] = b"MATLAB 5.0 MAT-file, written by olident.sim.sample_files".ljust(116)
    path.write_bytes(bytes(raw))
    return path


def monitor(folder: Path) -> Path:
    """Ten minutes at 20 Hz: a quiet line (sensor noise, a slow drift) plucked four times."""
    fs, f, zeta = 20.0, 2.0, 0.01
    wn = 2 * np.pi * f / np.sqrt(1 - zeta ** 2)
    rng = np.random.default_rng(14)
    t = np.arange(0.0, 600.0, 1.0 / fs)
    y = 12.0 + 2e-4 * t + rng.normal(0.0, 0.02, t.size)
    for s0, a in ((40.0, 3.0), (190.0, 2.0), (330.0, 4.0), (470.0, 2.5)):
        on = t >= s0
        tau = t[on] - s0
        y[on] += a * np.exp(-zeta * wn * tau) * np.cos(2 * np.pi * f * np.sqrt(1 - zeta ** 2) * tau)
    return write_csv(folder / "monitor.csv", {"t_s": t, "y_mm": y}, float_format="%.6g")


def _imu_motion(rate_hz: float = 100.0, seconds: float = 3.0):
    """The sensor on the line after a release: 1 g plus a decaying 5 Hz vertical acceleration."""
    t = np.arange(0.0, seconds, 1.0 / rate_hz)
    rng = np.random.default_rng(15)
    on = t >= 0.5
    acc_z = 1.0 + np.where(on, 0.3 * np.exp(-0.95 * (t - 0.5)) * np.cos(31.3 * (t - 0.5)), 0.0)
    acc_z = acc_z + rng.normal(0.0, 0.003, t.size)
    pitch = np.where(on, 0.8 * np.exp(-0.95 * (t - 0.5)) * np.sin(31.3 * (t - 0.5)), 0.0)
    return t, acc_z, pitch


def wifi_capture(folder: Path) -> Path:
    t, acc_z, pitch = _imu_motion()
    frames = []
    for ti, az, p in zip(t, acc_z, pitch):
        ms = int(round(ti * 1000))
        clock = (26, 12, 22, 10, 0, ms // 1000, ms % 1000)
        frames.append(encode_wifi_frame("WT5500001234", clock, (0.0, 0.0, az), (0.0, 25.0 * p, 0.0), (0.0, p, 0.0)))
    path = folder / "wt901wifi.bin"
    path.write_bytes(b"".join(frames))
    return path


def serial_capture(folder: Path) -> Path:
    t, acc_z, pitch = _imu_motion()
    out = bytearray()
    for ti, az, p in zip(t, acc_z, pitch):
        ms = int(round(ti * 1000))
        out += encode_packet("time", bytes([26, 12, 22, 10, 0, ms // 1000]) + struct.pack("<H", ms % 1000))
        out += encode_packet("acc", (0, 0, int(round(az / ACC_G)), 2500))
        out += encode_packet("gyro", (0, int(round(25.0 * p / GYRO_DPS)), 0, 0))
        out += encode_packet("angle", (0, int(round(p / ANGLE_DEG)), 0, 0))
    path = folder / "wt901-serial.bin"
    path.write_bytes(bytes(out))
    return path


WRITERS = (daq_ms, tdms, mat, monitor, wifi_capture, serial_capture)


def main(argv: list[str] | None = None) -> int:
    folder = Path(((argv if argv is not None else sys.argv[1:]) or ["data/formats"])[0])
    folder.mkdir(parents=True, exist_ok=True)
    for write in WRITERS:
        p = write(folder)
        print(f"wrote {p} ({p.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
