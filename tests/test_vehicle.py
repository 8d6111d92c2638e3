"""Vehicle model: Eq. (2) coefficients against scipy.signal.ss2tf; file validation."""

import numpy as np
import pytest
from scipy import signal

from flv_ros.core.errors import InputError
from flv_ros.core.vehicle import Vehicle, load_vehicle
from tests.helpers_core import vehicle_dict


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.mark.parametrize("t", [0.0, 35.0, 72.0, 101.3, 150.0])
@pytest.mark.parametrize("plane", ["pitch", "yaw"])
def test_tf_coefficients_match_ss2tf(vehicle, t, plane):
    model = vehicle.at(t).plane(plane)
    num, den = signal.ss2tf(model.A, model.B[:, None], np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    a1, a2, a3, a4 = model.tf_coefficients
    np.testing.assert_allclose(den, [1.0, a3, a4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(num[0][-2:], [a1, a2], rtol=1e-10, atol=1e-13)


def test_pitch_coefficients_follow_eq1_closed_form(vehicle):
    c = {k: float(np.interp(72.0, vehicle.times, v)) for k, v in vehicle.rigid.items()}
    z_a = c["rho"] * c["U0"] * c["S"] * (c["Cz_alpha"] - c["Cx0"]) / (2 * c["m"]) - c["T"] / (
        c["m"] * c["U0"])
    z_q = c["rho"] * c["S"] * c["D"] * c["Cz_q"] / (4 * c["m"]) + 1
    m_a = c["rho"] * c["U0"] ** 2 * c["S"] * c["x_ac"] * c["Cz_alpha"] / (2 * c["Iy"])
    m_q = c["rho"] * c["U0"] * c["S"] * c["D"] ** 2 * c["Cm_q"] / (4 * c["Iy"])
    b_a = -2 * c["C_T"] / (c["m"] * c["U0"])
    b_q = -2 * c["C_T"] * c["d_x"] / c["Iy"]
    a = vehicle.at(72.0).pitch.tf_coefficients
    np.testing.assert_allclose(
        a, [b_q, m_a * b_a - z_a * b_q, -(z_a + m_q), z_a * m_q - z_q * m_a], rtol=1e-12)


def test_default_vehicle_is_plausible(vehicle):
    assert vehicle.times.size >= 6
    assert vehicle.at(72.0).pitch.tf_coefficients[3] < 0.0  # aerodynamically unstable at max-q
    om = vehicle.modal_omega("pitch")
    assert 15.0 <= om[0, 0] <= 20.0 and np.all(np.diff(om[:, 0]) > 0)
    assert 40.0 <= om[0, 1] <= 50.0 and 85.0 <= om[0, 2] <= 95.0
    zeta = vehicle.modes["pitch"]["zeta"]
    assert np.all((zeta >= 0.005) & (zeta <= 0.02))


def test_interpolation_is_linear_in_flight_time(vehicle):
    mid = vehicle.at(66.0).pitch.omega
    ends = vehicle.at(60.0).pitch.omega + vehicle.at(72.0).pitch.omega
    np.testing.assert_allclose(mid, 0.5 * ends)


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda d: d["rigid"].pop("Iy"), "rigid.Iy"),
        (lambda d: d["rigid"].__setitem__("S", "big"), "rigid.S"),
        (lambda d: d["modes"]["pitch"][1].__setitem__("zeta", -0.01), "modes.pitch[1].zeta"),
        (lambda d: d["flight_time_s"].__setitem__(3, 10.0), "flight_time_s[3]"),
        (lambda d: d["rigid"].__setitem__("m", [1.0, 2.0]), "rigid.m"),
        (lambda d: d["servo"].pop("delay_s"), "servo.delay_s"),
    ],
)
def test_bad_vehicle_names_the_key(mutate, key):
    data = vehicle_dict()
    mutate(data)
    with pytest.raises(InputError) as info:
        Vehicle(data, source="v.yaml")
    assert info.value.key == key and info.value.source == "v.yaml"
    assert "\n" not in str(info.value)
