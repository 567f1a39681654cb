"""The files labs already have, each written by its own library (or, for LabVIEW's text format, in
the layout NI documents), read back to the same fit as the CSV of the same samples."""
import struct

import numpy as np
import pytest

import olident
from olident.errors import InputError
from olident.io.recording import write_csv

T = np.arange(0, 6, 0.005)                    # 200 Hz, 6 s: the paper's bench
RNG = np.random.default_rng(11)
Y = 1 + 0.3 * np.exp(-0.95 * T) * np.cos(31.29 * T) + 0.002 * RNG.normal(size=T.size)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The fit of the same samples from a CSV: every format must give exactly this."""
    p = tmp_path_factory.mktemp("ref") / "ref.csv"
    write_csv(p, {"t_s": T, "acc_z_g": Y}, float_format="%.10f")
    return olident.fit(str(p))


def same_fit(a, b):
    # the samples are the same to 1e-10 (the CSV's 10 decimals), so the estimates agree far inside
    # their standard errors; 1e-6 relative leaves room for float formatting only
    for name in ("omega_n", "zeta"):
        assert a.params[name].value == pytest.approx(b.params[name].value, rel=1e-6), name


def write_lvm(path, t, chans, segments=1, x_columns="One", decimal="."):
    """A LabVIEW Measurement file in NI's documented layout: the file header, then per segment a
    header (Channels, Samples, X0, Delta_X …) closed by ***End_of_Header***, the names line
    (X_Value, the channels, Comment) and tab-separated rows; CR-LF line ends."""
    names = list(chans)
    bounds = np.linspace(0, len(t), segments + 1).astype(int)
    num = lambda v: f"{v:.10f}".replace(".", decimal)  # noqa: E731
    lines = ["LabVIEW Measurement\t", "Writer_Version\t2", "Reader_Version\t2", "Separator\tTab",
             f"Decimal_Separator\t{decimal}", "Multi_Headings\tNo", f"X_Columns\t{x_columns}", "Time_Pref\tRelative",
             "Operator\tlab", "Date\t2026/12/14", "Time\t10:00:00.000", "***End_of_Header***\t", "\t"]
    for a, b in zip(bounds[:-1], bounds[1:]):
        k = len(names)
        lines += [f"Channels\t{k}\t", "Samples\t" + "\t".join([str(b - a)] * k) + "\t",
                  "Date\t" + "\t".join(["2026/12/14"] * k) + "\t", "Time\t" + "\t".join(["10:00:00.000"] * k) + "\t",
                  "X_Dimension\t" + "\t".join(["Time"] * k) + "\t",
                  "X0\t" + "\t".join([f"{t[a]:.16E}".replace(".", decimal)] * k) + "\t",
                  "Delta_X\t" + "\t".join([num(t[1] - t[0])] * k) + "\t", "***End_of_Header***\t",
                  "X_Value\t" + "\t".join(names) + "\tComment"]
        lines += [(num(t[i]) if x_columns == "One" else "") + "\t" + "\t".join(num(chans[c][i]) for c in names)
                  for i in range(a, b)]
        lines.append("")
    path.write_text("\r\n".join(lines) + "\r\n")


@pytest.mark.parametrize("kw", [{}, {"segments": 3}, {"x_columns": "No"}, {"x_columns": "No", "segments": 3},
                                {"decimal": ","}])
def test_labview_lvm(tmp_path, reference, kw):
    p = tmp_path / "a.lvm"
    write_lvm(p, T, {"acc_z": Y, "acc_x": 0 * Y}, **kw)
    same_fit(olident.fit(str(p), signal="acc_z"), reference)
    assert not list(tmp_path.glob("*.pkl"))       # lvm_read's cache is switched off: nothing written beside it


def test_ni_tdms_with_and_without_waveform_timing(tmp_path, reference):
    from nptdms import ChannelObject, TdmsWriter
    p = tmp_path / "a.tdms"
    with TdmsWriter(p) as w:
        w.write_segment([ChannelObject("Accel", "Z", Y, properties={"wf_increment": 0.005, "wf_start_offset": 0.0}),
                         ChannelObject("Accel", "X", 0 * Y, properties={"wf_increment": 0.005}),
                         ChannelObject("Raw", "time", T), ChannelObject("Raw", "z", Y)])
    same_fit(olident.fit(str(p), signal="Accel/Z"), reference)
    same_fit(olident.fit(str(p), signal="Raw/z"), reference)               # time from the group's time channel
    with pytest.raises(InputError, match="'Accel/Z', 'Accel/X', 'Raw/time', 'Raw/z'"):
        olident.fit(str(p))                                                  # several channels: listed
    with pytest.raises(InputError, match="no channel 'Accel/Y'"):
        olident.fit(str(p), signal="Accel/Y")


def test_matlab_v5_and_v73(tmp_path, reference):
    import h5py
    from scipy.io import savemat
    savemat(tmp_path / "a.mat", {"t": T, "acc": Y, "note": "pluck 3"})
    savemat(tmp_path / "fs.mat", {"fs": 200.0, "acc": Y})
    same_fit(olident.fit(str(tmp_path / "a.mat"), signal="acc"), reference)
    same_fit(olident.fit(str(tmp_path / "fs.mat")), reference)               # time from the fs scalar
    # v7.3 is HDF5 behind MATLAB's 512-byte header; MATLAB stores a vector as 1×N
    p = tmp_path / "v73.mat"
    with h5py.File(p, "w", userblock_size=512) as f:
        f.create_dataset("acc", data=Y[None, :])
        f.create_dataset("t", data=T[None, :])
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Dec 14 10:00:00 2026 HDF5 schema 1.00 ."
    with open(p, "r+b") as fh:
        fh.write(head.ljust(116, b" ") + b"\0" * 8 + struct.pack("<H", 0x0200) + b"IM")
    same_fit(olident.fit(str(p), signal="acc"), reference)


def test_hdf5_time_from_an_attribute_or_a_sibling(tmp_path, reference):
    import h5py
    p = tmp_path / "a.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("run1/acc", data=Y).attrs["sampling_rate"] = 200.0
        f.create_dataset("run2/acc", data=Y)
        f.create_dataset("run2/t", data=T)
    same_fit(olident.fit(str(p), signal="/run1/acc"), reference)
    same_fit(olident.fit(str(p), signal="/run2/acc"), reference)
    with pytest.raises(InputError, match="'/run1/acc', '/run2/acc', '/run2/t'"):
        olident.fit(str(p))


def test_parquet_feather_and_wav(tmp_path, reference):
    import pyarrow as pa
    import pyarrow.feather as pf
    import pyarrow.parquet as pq
    from scipy.io import wavfile
    table = pa.table({"t_s": T, "acc_z_g": Y})
    pq.write_table(table, tmp_path / "a.parquet")
    pf.write_feather(table, tmp_path / "a.feather")
    same_fit(olident.fit(str(tmp_path / "a.parquet")), reference)
    same_fit(olident.fit(str(tmp_path / "a.feather")), reference)
    wavfile.write(tmp_path / "a.wav", 200, Y.astype(np.float32))              # time from the sample rate
    w = olident.fit(str(tmp_path / "a.wav"))
    for name in ("omega_n", "zeta"):   # float32 samples: 1e-7 relative, far inside the fit's errors
        assert w.params[name].value == pytest.approx(reference.params[name].value, rel=1e-4)
    stereo = np.column_stack([Y, 0 * Y]).astype(np.float32)
    wavfile.write(tmp_path / "s.wav", 200, stereo)
    with pytest.raises(InputError, match="'ch0', 'ch1'"):
        olident.fit(str(tmp_path / "s.wav"))
    same_fit_ok = olident.fit(str(tmp_path / "s.wav"), signal="ch0")
    assert same_fit_ok.params["omega_n"].value == pytest.approx(w.params["omega_n"].value, rel=1e-9)


def test_format_overrides_the_extension_and_bad_files_say_what_they_are_not(tmp_path, run_cli, reference):
    import pyarrow as pa
    import pyarrow.parquet as pq
    p = tmp_path / "record.bin"
    pq.write_table(pa.table({"t_s": T, "acc_z_g": Y}), p)
    code, out, err = run_cli("fit", p, "--format", "parquet", "--json")
    assert code == 0, err
    bad = tmp_path / "bad.tdms"
    bad.write_bytes(b"not a tdms file at all")
    code, _, err = run_cli("fit", bad)
    assert code == 1 and ("cannot read it as a TDMS file" in err or "holds no channel" in err), err
    assert "Traceback" not in err
    code, _, err = run_cli("fit", p, "--format", "xls")
    assert code == 2 and "invalid choice" in err


def test_the_report_takes_these_files_too(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    p = tmp_path / "a.parquet"
    pq.write_table(pa.table({"t_s": T, "acc_z_g": Y}), p)
    rep = olident.report([p], tmp_path / "r.pdf", mass_kg=6.6)
    assert rep.inputs[0]["kind"] == "free-vibration record" and rep.pages >= 3


def test_time_stamps_as_datetimes_and_structs_named(tmp_path, reference):
    # NI's DateTime channels and pandas' timestamp columns are the usual time layouts
    import pyarrow as pa
    import pyarrow.parquet as pq
    from scipy.io import savemat
    stamps = np.datetime64("2026-12-14T10:00:00", "us") + (T * 1e6).astype("timedelta64[us]")
    pq.write_table(pa.table({"time": stamps, "acc_z_g": Y}), tmp_path / "ts.parquet")
    same_fit(olident.fit(str(tmp_path / "ts.parquet"), time="time"), reference)
    savemat(tmp_path / "s.mat", {"rec": {"acc": Y, "fs": 200.0}})
    with pytest.raises(InputError, match="'rec' is a struct or cell"):
        olident.fit(str(tmp_path / "s.mat"))
