"""Readers take nothing on trust: run.json and rig profiles are validated against their schemas,
paths run.json names stay inside the Recording, only regular files are read."""
import json
import os
import shutil
import threading

import pytest

import olident
from olident import rigs
from olident.errors import InputError, OlidentError, ProfileError

from .conftest import ROOT

TRIAL = ROOT / "data" / "trajectory" / "original-1"


def trial_copy(tmp_path, edit=None):
    dst = tmp_path / "trial"
    shutil.copytree(TRIAL, dst)
    if edit:
        run = json.loads((dst / "run.json").read_text())
        edit(run)
        (dst / "run.json").write_text(json.dumps(run))
    return dst


def test_a_plan_path_outside_the_recording_is_refused_and_not_echoed(tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("t_s,theta2_deg,theta3_deg\n0,PASSWORD,1\n")
    for name in (str(secret), "../secret.csv"):
        d = trial_copy(tmp_path / name.replace("/", "_"), lambda r: r["experiment"].update(plan=name))
        if name.startswith(".."):
            shutil.copy(secret, d.parent / "secret.csv")
        with pytest.raises(OlidentError) as exc:
            olident.analyze([d])
        assert "PASSWORD" not in str(exc.value) and "plan" in str(exc.value)


def test_a_plan_symlinked_out_of_the_folder_is_refused(tmp_path):
    d = trial_copy(tmp_path)
    outside = tmp_path / "elsewhere.csv"
    shutil.copy(d / "plan.csv", outside)
    (d / "plan.csv").unlink()
    os.symlink(outside, d / "plan.csv")
    with pytest.raises(OlidentError, match="outside the Recording folder"):
        olident.analyze([d])


def test_a_fifo_or_a_device_is_refused_without_hanging(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    done = []
    th = threading.Thread(target=lambda: done.append(pytest.raises(InputError, olident.fit, str(fifo))), daemon=True)
    th.start()
    th.join(10)
    assert done, "fit hung on a FIFO"
    with pytest.raises(InputError, match="not a regular file"):
        olident.fit("/dev/zero")
    d = trial_copy(tmp_path)
    (d / "laser_y.csv").unlink()
    os.mkfifo(d / "laser_y.csv")
    with pytest.raises(OlidentError, match="not a regular file"):
        olident.analyze([d])


@pytest.mark.parametrize("content,words", [
    ("null", "it must be a table"), ("[1, 2]", "it must be a table"),
    ('{"rig": null, "experiment": {"kind": "trajectory", "plan_start_s": "abc"}}', "experiment.plan_start_s"),
    ('{"experiment": {"kind": "trajectory"}, "rig": {"geometry": {"l2_m": -0.2}}}', "rig.geometry.l2_m"),
    ('{"experiment": {"kind": "trajectory"}, "rig": {"geometry": {"l3_m": NaN}}}', "not a finite number"),
])
def test_malformed_run_json_is_named_field_by_field(tmp_path, content, words):
    d = trial_copy(tmp_path)
    (d / "run.json").write_text(content)
    with pytest.raises(InputError, match=words.replace(".", r"\.")):
        olident.read(d)


@pytest.mark.parametrize("body,words", [
    ("[imu]\nbind = '127.0.0.1'\nport = 70000\n", "imu.port: 70000 is not allowed"),
    ("[laser_x]\nrate_hz = 100\n", "laser_x: 'port' is a required property"),
    ("[imu]\nrate_hz = 'abc'\n", "imu.rate_hz"),
    ("[imu]\nrate = 200\n", "unknown key"),
    ("[line]\nk_N_m = -5.0\n", "line.k_N_m"),
    ("[rig.masses]\nm0_kg = -6.6\n", "rig.masses.m0_kg"),
])
def test_bad_rig_profiles_are_refused_naming_the_key(tmp_path, body, words):
    p = tmp_path / "p.toml"
    p.write_text(body)
    with pytest.raises(ProfileError, match=words.replace(".", r"\.").replace("'", ".")):
        rigs.load(p)


def test_a_profile_with_no_device_and_a_nan_duration_are_refused(run_cli, tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("[rig]\nname = 'nothing'\nsimulated = true\n")
    code, _, err = run_cli("record", "--rig", empty, "--duration", 1, "--out", tmp_path / "r")
    assert code == 1 and "names no device" in err
    code, _, err = run_cli("record", "--duration", "nan", "--out", tmp_path / "r2")
    assert code == 2 and "--duration must be a positive number" in err


def test_a_trajectory_recording_shorter_than_its_plan_is_refused_before_it_starts(run_cli, tmp_path):
    sim = tmp_path / "sim"
    assert run_cli("simulate", "--strategy", "original", "--out", sim)[0] == 0   # a 5 s motion
    code, _, err = run_cli("record", "--experiment", "trajectory", "--plan", sim / "original.csv",
                           "--duration", 2, "--out", tmp_path / "t")
    assert code == 1 and "ends before the planned motion does" in err
    assert not (tmp_path / "t" / "imu.csv").exists()     # nothing was recorded
