"""The bundled rig profiles parse and name every field the recorder reads; they are found by name."""
import pytest

from olident import rigs
from olident.protocols.modbus_laser import LaserProfile


@pytest.mark.parametrize("name", ["sim", "bench-2m"])
def test_profiles_parse_and_are_complete(name):
    cfg = rigs.load(name)
    geo = cfg["rig"]["geometry"]
    assert set(geo) == {"l1_m", "l2_m", "l3_m", "l4_m", "L1_m", "L2_m", "theta4_deg", "theta4p_deg"}
    assert set(cfg["rig"]["masses"]) == {"m0_kg", "m2_kg", "m3_kg"}
    for axis in ("laser_x", "laser_y"):
        unknown = set(cfg[axis]) - set(LaserProfile.__dataclass_fields__)
        assert not unknown, unknown
    assert set(cfg["joints"]["motors"]) == {"theta2", "theta3"}
    assert cfg["imu"]["transport"] == "udp"
