"""Hostile and broken files, part 2: nothing allocates what a header claims, no message grows with
its input, a known reason is said instead of "internal error", and a confident wrong answer gets a
warning or a refusal.

The huge-declared files run in a subprocess under an address-space cap (resource.setrlimit) that
the declared size exceeds many times over: before the budget checks they died of MemoryError
("internal error") or were killed; now they are refused before any allocation, naming the size.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import olident
from olident.errors import bounded, shown
from olident.sim import synthetic

from .conftest import ROOT

CAP_BYTES = 1_500 * 2 ** 20     # the subprocess's address space: imports fit, 7 GiB of samples do not


def run_capped(*args, env=None) -> subprocess.CompletedProcess:
    code = ("import resource, sys\n"
            f"resource.setrlimit(resource.RLIMIT_AS, ({CAP_BYTES}, {CAP_BYTES}))\n"
            "from olident.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                          timeout=120, cwd=ROOT, env=env)


def assert_refused(p, *words):
    assert p.returncode == 1, (p.returncode, p.stderr[-600:])
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr, p.stderr[-600:]
    for w in words:
        assert w in p.stderr, p.stderr[-600:]


def test_an_hdf5_dataset_declaring_a_billion_samples_is_refused_before_it_is_read(tmp_path):
    import h5py
    path = tmp_path / "huge.h5"
    with h5py.File(path, "w") as f:      # chunked, never written: 1.4 kB on disk
        f.create_dataset("y", shape=(10 ** 9,), dtype="f8", chunks=(10_000,)).attrs["dt"] = 1e-3
    assert path.stat().st_size < 10_000
    assert_refused(run_capped("fit", path), "1,000,000,000 samples", "7.45 GiB", "--max-samples", "OLIDENT_MAX_SAMPLES")


def test_a_gzip_dataset_whose_zeros_expand_to_gigabytes_is_refused_by_its_shape(tmp_path):
    import h5py
    path = tmp_path / "zeros.h5"
    with h5py.File(path, "w") as f:
        d = f.create_dataset("y", shape=(500_000_000,), dtype="f8", chunks=(1_000_000,), compression="gzip")
        d[:1_000_000] = 0.0
        d.attrs["dt"] = 1e-3
    assert_refused(run_capped("fit", path), "500,000,000 samples")


def test_the_budget_is_the_users_to_set_and_names_what_declared_it(tmp_path, run_cli):
    code, _, err = run_cli("fit", ROOT / "data" / "formats" / "decay.tdms", "--signal", "Accel/Z",
                           "--max-samples", 1000)
    assert code == 1 and "channel 'Accel/Z' declares 6,000 samples" in err
    code, _, err = run_cli("fit", ROOT / "data" / "formats" / "pluck.mat", "--signal", "acc", "--time", "t",
                           "--max-samples", 1000)
    assert code == 1 and "variable 't' declares 4,000 samples" in err
    code, _, err = run_cli("fit", ROOT / "data" / "free-vibration" / "run1.csv", "--max-samples", 100)
    assert code == 1 and "the file declares" in err
    code, out, _ = run_cli("fit", ROOT / "data" / "formats" / "decay.tdms", "--signal", "Accel/Z",
                           "--max-samples", 10_000)
    assert code == 0 and "ωn" in out
    code, _, err = run_cli("fit", ROOT / "data" / "free-vibration" / "run1.csv", "--max-samples", 0)
    assert code == 2 and "--max-samples must be 1 or more" in err


@pytest.mark.parametrize("body, what", [
    (b"t_s,y\n" + b"\x00" * 10_000_000, "NUL bytes after the header"),
    (b"t_s,y\n0,1\n0.01," + b"x" * 5_000_000 + b"\n0.02,3\n", "a 5 MB cell"),
    (b"t_s," + b"y" * 3_000_000 + b"\n0,1\n", "a 3 MB header"),
])
def test_no_message_grows_with_its_input(tmp_path, run_cli, body, what):
    path = tmp_path / "big.csv"
    path.write_bytes(body)
    code, _, err = run_cli("fit", path, "--signal", "9")
    assert code == 1 and len(err) < 3000, (what, len(err), err[:300])
    assert "\x00" not in err


def test_shown_and_bounded_keep_values_short():
    assert shown("x" * 10_000).endswith("(10,002 characters)") and len(shown("x" * 10_000)) < 100
    assert shown(float("1e308")) == "1e+308" and len(shown(10 ** 400)) < 30
    assert shown("\x00\x01") == "'\\x00\\x01'"
    msg = bounded("a" * 50_000 + "\x07" + "z" * 50_000)
    assert len(msg) < 2200 and "characters left out" in msg and msg.endswith("z" * 100) and "\x07" not in msg


def test_known_reasons_instead_of_internal_errors(tmp_path, run_cli):
    from nptdms import ChannelObject, TdmsWriter
    from scipy.io import wavfile
    (tmp_path / "empty.lvm").write_text("")
    wavfile.write(tmp_path / "empty.wav", 1000, np.zeros(0, np.int16))
    with TdmsWriter(str(tmp_path / "inc.tdms")) as w:
        w.write_segment([ChannelObject("g", "c", np.cos(np.arange(5000) / 30.0), {"wf_increment": "abc"})])
    import h5py
    with h5py.File(tmp_path / "gz.h5", "w") as f:
        f.create_dataset("y", data=np.cos(np.arange(20_000) / 30.0), chunks=(1000,), compression="gzip").attrs["dt"] = 1e-3
    raw = bytearray((tmp_path / "gz.h5").read_bytes())
    for i in range(len(raw) // 2, len(raw) // 2 + 200):   # a corrupt compressed chunk
        raw[i] ^= 0x5A
    (tmp_path / "gz.h5").write_bytes(bytes(raw))
    for name, words in (("empty.lvm", "is empty"), ("empty.wav", "holds no samples"),
                        ("inc.tdms", "wf_increment 'abc'"), ("gz.h5", "cannot read it as HDF5 data")):
        code, _, err = run_cli("fit", tmp_path / name)
        assert code == 1 and words in err and "internal error" not in err, (name, err)


def test_a_wav_header_of_seven_bits_per_sample_is_refused(tmp_path, run_cli):
    import struct

    from scipy.io import wavfile
    t = np.arange(10_000) / 1000.0
    wavfile.write(tmp_path / "ok.wav", 1000, (2e4 * np.exp(-0.3 * t) * np.cos(2 * np.pi * 5 * t)).astype(np.int16))
    raw = bytearray((tmp_path / "ok.wav").read_bytes())
    i = raw.find(b"fmt ")
    raw[i + 22:i + 24] = struct.pack("<H", 7)      # bits per sample: 7
    (tmp_path / "bits7.wav").write_bytes(bytes(raw))
    code, _, err = run_cli("fit", tmp_path / "bits7.wav")
    assert code == 1 and "7 bits per sample" in err and "WAV standard" in err
    code, out, _ = run_cli("fit", tmp_path / "ok.wav", "--json")
    assert code == 0 and json.loads(out)["params"]["f_n"]["value"] == pytest.approx(5.0, rel=1e-3)


def test_a_mass_no_bench_can_weigh_is_refused(run_cli):
    code, _, err = run_cli("fit", ROOT / "data" / "free-vibration" / "run1.csv", "--mass", "1e308")
    assert code == 2 and "--mass must lie between" in err and "1e+308" in err
    from olident.errors import ParameterError
    with pytest.raises(ParameterError):
        olident.fit(ROOT / "data" / "free-vibration" / "run1.csv", mass_kg=5e6)


def test_a_run_json_status_the_recorder_never_writes_is_refused(tmp_path, run_cli):
    trial = tmp_path / "t"
    shutil.copytree(ROOT / "data" / "trajectory" / "adjust2-1", trial)
    doc = json.loads((trial / "run.json").read_text())
    doc["status"] = "🤖"
    (trial / "run.json").write_text(json.dumps(doc))
    code, _, err = run_cli("analyze", trial)
    assert code == 1 and "status" in err and "must be one of" in err


def test_a_decay_clipped_hard_is_fitted_on_what_is_left_and_says_so():
    """3 g clipped at ±0.1 g: 39 % of the samples on the rails. It used to pass as unclipped (the rule
    took a record mostly on its extremes for a step) and gave ζ = 0.0075 for 0.030 in silence."""
    r = synthetic.daq_record(fs_hz=1000, duration_s=10, f_hz=5, zeta=0.03, lead_s=1, amplitude=3.0, snr_db=40, seed=4)
    res = olident.fit((r.t, np.clip(r.y, -0.1, 0.1)))
    warned = [w for w in res.warnings if "rails" in w]
    assert warned and "may be biased" in warned[0]
    assert abs(res.params["zeta"].value - 0.03) < 0.1 * 0.03   # no longer a factor 4 off
    step = np.where(r.t < 5, -1.0, 1.0)                          # a step is still no clipped decay
    from olident.identify.window import clipped_mask
    assert not clipped_mask(step).any()


def test_a_plan_longer_than_any_bench_drives_is_refused_before_it_is_read(tmp_path, run_cli, monkeypatch):
    from olident.acquisition import record
    monkeypatch.setattr(record, "PLAN_MAX_ROWS", 1000)       # the rule at a size a test writes quickly
    plan = tmp_path / "plan.csv"
    plan.write_text("t_s,theta2_deg,theta3_deg\n" + "".join(f"{i * 0.01:.2f},10,20\n" for i in range(3000)))
    code, _, err = run_cli("record", "--rig", "sim", "--experiment", "trajectory", "--plan", plan, "--dry-run",
                           "--duration", 1, "--out", tmp_path / "dry")
    assert code == 1 and "more than 1,000 rows" in err and "split it" in err
    assert not (tmp_path / "dry").exists() or not any((tmp_path / "dry").iterdir())
    # a first line of 70 kB (a long comment) hid the rows behind it from an estimate made from the head
    plan.write_text("# " + "x" * 70_000 + "\nt_s,theta2_deg,theta3_deg\n"
                    + "".join(f"{i * 0.01:.2f},10,20\n" for i in range(3000)))
    code, _, err = run_cli("record", "--rig", "sim", "--experiment", "trajectory", "--plan", plan, "--dry-run",
                           "--duration", 1, "--out", tmp_path / "dry2")
    assert code == 1 and "more than 1,000 rows" in err, err


def test_a_text_file_whose_long_first_line_hides_its_rows_is_still_counted_against_the_budget(tmp_path, run_cli):
    """The rows of a CSV are counted, streamed, before pandas reads it, not extrapolated from the head:
    a 70 kB first line made 5,000 rows look like 1 before."""
    f = tmp_path / "long-head.csv"
    f.write_text("# " + "x" * 70_000 + "\nt,y\n" + "".join(f"{i * 0.005:.3f},{i % 7}\n" for i in range(5000)))
    code, _, err = run_cli("fit", f, "--max-samples", 1000)
    assert code == 1 and "the file declares 5,00" in err, err


@pytest.mark.parametrize("content, rows", [(b"", 0), (b"a\n", 1), (b"a\nb", 2), (b"a\rb\r", 2),
                                           (b"a\r\nb\r\n", 2), (b"a\n" * 5000, 5000)])
def test_count_rows_counts_every_line_end_once(tmp_path, content, rows):
    from olident.io.recording import count_rows
    f = tmp_path / "f.txt"
    f.write_bytes(content)
    assert count_rows(f, block=7) == rows                  # a block smaller than a row: the seams hold
    if rows > 10:
        assert 10 < count_rows(f, stop_after=10, block=7) < rows     # stops early, past the limit


@pytest.mark.parametrize("mutation, suspect", [("geometry in mm", "lengths in mm written as m"),
                                               ("lasers in m", "metres written in the mm column")])
def test_a_trial_whose_units_cannot_both_hold_is_refused_naming_the_suspect(tmp_path, run_cli, mutation, suspect):
    """Before: end errors of 468 m (geometry in mm labelled m) and 256 mm (laser distances in m)
    reported as results. The lasers' distances and those the geometry implies now must agree within
    a factor 3 (they differ by the base's millimetres)."""
    import pandas as pd
    trial = tmp_path / "t"
    shutil.copytree(ROOT / "data" / "trajectory" / "adjust2-1", trial)
    if mutation == "geometry in mm":
        doc = json.loads((trial / "run.json").read_text())
        geo = doc["rig"]["geometry"]
        for k in geo:
            if k.endswith("_m"):
                geo[k] *= 1000
        (trial / "run.json").write_text(json.dumps(doc))
    else:
        for axis in ("x", "y"):
            f = pd.read_csv(trial / f"laser_{axis}.csv")
            f["distance_mm"] /= 1000
            f.to_csv(trial / f"laser_{axis}.csv", index=False)
    code, _, err = run_cli("analyze", trial)
    assert code == 1 and "unit error" in err and suspect in err, err
    code, out, _ = run_cli("analyze", ROOT / "data" / "trajectory" / "adjust2-1")
    assert code == 0 and "Table 3" in out


def test_a_truncated_tdms_file_is_read_with_a_warning_that_says_so(tmp_path, run_cli):
    from nptdms import ChannelObject, TdmsWriter
    t = np.arange(20_000) / 1000.0
    with TdmsWriter(str(tmp_path / "full.tdms")) as w:
        w.write_segment([ChannelObject("g", "c", np.exp(-0.3 * t) * np.cos(2 * np.pi * 5 * t), {"wf_increment": 1e-3})])
    raw = (tmp_path / "full.tdms").read_bytes()
    (tmp_path / "cut.tdms").write_bytes(raw[:len(raw) // 2])
    code, out, err = run_cli("fit", tmp_path / "cut.tdms", "--json")
    assert code == 0 and "WARNING" not in err        # the library's lines are the result's warnings now
    warnings = json.loads(out)["warnings"]
    assert any("TDMS file is truncated" in w for w in warnings), warnings
    code, out, _ = run_cli("fit", tmp_path / "full.tdms", "--json")
    assert code == 0 and not any("truncated" in w for w in json.loads(out)["warnings"])


FUZZ = r"""
import collections, json, os, random, resource, sys
from pathlib import Path
resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))
from olident.errors import OlidentError
from olident.io.recording import read_signal
n, folder, sources = int(sys.argv[1]), Path(sys.argv[2]), [Path(p) for p in sys.argv[3:]]
rng = random.Random(7)
out, bugs = collections.Counter(), []
for src in sources:
    raw = src.read_bytes()
    for i in range(n):
        b = bytearray(raw)
        for _ in range(rng.randint(1, 8)):        # sizes, shapes, dtypes, offsets: the first kilobyte
            pos = rng.randrange(min(len(b), 1024))
            b[pos] = rng.randrange(256) if rng.random() < 0.7 else rng.choice([0, 0xFF, 0x7F, 0x80])
        p = folder / f"m{i}{src.suffix}"
        p.write_bytes(bytes(b))
        try:
            read_signal(p)
            out["read"] += 1
        except OlidentError:
            out["refused"] += 1
        except BaseException as exc:  # noqa: BLE001 - what the test counts as a bug
            out["bug"] += 1
            bugs.append(f"{src.name} #{i}: {type(exc).__name__}: {str(exc)[:120]}")
print(json.dumps({"counts": out, "bugs": bugs}))
"""


def test_header_mutations_of_every_binary_format_are_read_or_refused_within_memory(tmp_path):
    """Seeded byte mutations in the first kilobyte of a TDMS, a MAT, an HDF5 and a WAV file, under a
    1.5 GB address-space cap: each is read or refused with olident's error; never another exception,
    a MemoryError or a killed process. (Found on the way: npTDMS allocating what a mutated header
    declared, h5py failing on attributes outside the readers' guard, WAV headers claiming 2 GB.)"""
    import h5py
    from scipy.io import wavfile
    t = np.arange(8000) / 1000.0
    y = np.exp(-0.3 * t) * np.cos(2 * np.pi * 5 * t)
    with h5py.File(tmp_path / "src.h5", "w") as f:
        f.create_dataset("y", data=y, chunks=(1000,), compression="gzip").attrs["dt"] = 1e-3
    wavfile.write(tmp_path / "src.wav", 1000, (2e4 * y).astype(np.int16))
    sources = [ROOT / "data" / "formats" / "decay.tdms", ROOT / "data" / "formats" / "pluck.mat",
               tmp_path / "src.h5", tmp_path / "src.wav"]
    work = tmp_path / "m"
    work.mkdir()
    env = {**__import__("os").environ, "OLIDENT_MAX_SAMPLES": "2000000"}
    p = subprocess.run([sys.executable, "-c", FUZZ.replace("CAP", str(CAP_BYTES)), "40", str(work), *map(str, sources)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert p.returncode == 0, p.stderr[-1500:]
    doc = json.loads(p.stdout.strip().splitlines()[-1])
    assert doc["bugs"] == [] and sum(doc["counts"].values()) == 160, doc
    assert doc["counts"]["refused"] > 20 and doc["counts"]["read"] > 20   # both outcomes happen


def test_the_budget_follows_an_address_space_limit_and_a_containers_cgroup(monkeypatch):
    """Under ``ulimit -v`` or a container's memory limit the machine's MemAvailable overstates what the
    process may take: the budget is the least of the three (a 24 GiB host, a 4 GiB cap: ~20M samples,
    not ~120M)."""
    cap = 4 * 2 ** 30
    code = ("import resource\n"
            f"resource.setrlimit(resource.RLIMIT_AS, ({cap}, {cap}))\n"
            "from olident.io import budget\nprint(budget.max_samples())\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT,
                       env={k: v for k, v in os.environ.items() if k != "OLIDENT_MAX_SAMPLES"})
    from olident.io import budget
    assert p.returncode == 0, p.stderr
    assert budget.FLOOR <= int(p.stdout) <= cap // budget.BYTES_PER_SAMPLE
    files = {"/sys/fs/cgroup/memory.max": None, "/sys/fs/cgroup/memory/memory.limit_in_bytes": 3 * 2 ** 30,
             "/sys/fs/cgroup/memory/memory.usage_in_bytes": 2 ** 30}        # cgroup v1, 2 GiB of room
    monkeypatch.setattr(budget, "_read_int", lambda path: files.get(path))
    assert budget._cgroup_room() == 2 * 2 ** 30
    files["/sys/fs/cgroup/memory/memory.limit_in_bytes"] = 9223372036854771712   # v1's "unlimited"
    assert budget._cgroup_room() is None
    files.update({"/sys/fs/cgroup/memory.max": 2 ** 31, "/sys/fs/cgroup/memory.current": 2 ** 30})  # v2
    assert budget._cgroup_room() == 2 ** 30
