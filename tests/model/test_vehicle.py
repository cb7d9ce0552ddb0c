import math

import numpy as np
import pytest

from trackmpc.errors import InvalidParameterError
from trackmpc.model.vehicle import Payload, VehicleParams


def test_defaults_are_table_1():
    v = VehicleParams()
    assert (v.mass_kg, v.track_gauge_m, v.contact_length_m, v.track_width_m) == (
        220.0,
        0.68,
        0.95,
        0.15,
    )
    assert (v.cog_height_m, v.sprocket_radius_m, v.max_power_w, v.rated_torque_nm) == (
        0.25,
        0.11,
        1600.0,
        60.0,
    )
    assert (v.length_m, v.width_m, v.height_m, v.control_period_s) == (1.30, 0.82, 0.53, 0.1)


def test_bare_vehicle_mass_properties_are_the_box():
    props = VehicleParams().mass_properties()
    assert props.mass_kg == 220.0
    assert props.yaw_inertia_kgm2 == pytest.approx(220.0 * (1.30**2 + 0.82**2) / 12.0)
    np.testing.assert_allclose(props.cog_m, [0.0, 0.0, 0.25])


def test_payload_shifts_cog_and_uses_parallel_axis_theorem():
    v = VehicleParams(payload=Payload(mass_kg=100.0, position_m=(0.2, -0.1, 0.45)))
    props = v.mass_properties()
    assert props.mass_kg == 320.0
    cog = props.cog_m
    np.testing.assert_allclose(
        cog, [100 * 0.2 / 320, -100 * 0.1 / 320, (220 * 0.25 + 100 * 0.45) / 320]
    )
    # Independent oracle: inertia about the origin minus m |r_G|^2 (parallel axis, other way round).
    j_origin = 220.0 * (1.30**2 + 0.82**2) / 12.0 + 100.0 * (0.2**2 + 0.1**2)
    assert props.yaw_inertia_kgm2 == pytest.approx(j_origin - 320.0 * (cog[0] ** 2 + cog[1] ** 2))


def test_with_payload_keeps_bare_vehicle():
    v = VehicleParams().with_payload(50.0)
    assert v.mass_kg == 220.0 and v.payload.mass_kg == 50.0
    assert v.mass_properties().mass_kg == 270.0


@pytest.mark.parametrize(
    "field,value",
    [
        ("mass_kg", -1.0),
        ("track_gauge_m", 0.0),
        ("contact_length_m", math.nan),
        ("control_period_s", -0.1),
    ],
)
def test_invalid_values_are_rejected_with_the_field_name(field, value):
    with pytest.raises(InvalidParameterError, match=field):
        VehicleParams(**{field: value})


def test_invalid_payload_rejected():
    with pytest.raises(ValueError, match="mass_kg"):
        Payload(mass_kg=-5.0)
    with pytest.raises(ValueError, match="position_m"):
        Payload(mass_kg=5.0, position_m=(0.0, 1.0))
    with pytest.raises(ValueError, match="track_width_m"):
        VehicleParams(track_width_m=0.7)
