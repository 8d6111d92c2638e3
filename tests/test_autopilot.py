"""Autopilot design rule checked with python-control on the same loop."""

import control
import numpy as np
import pytest

from flv_ros.core.autopilot import design_gains, rigid_attitude_response
from flv_ros.core.vehicle import load_vehicle

VEHICLE = load_vehicle()


@pytest.mark.parametrize("t", list(VEHICLE.times))
def test_design_meets_crossover_and_phase_margin(t):
    state = VEHICLE.at(t)
    model, servo = state.pitch, state.servo
    g = design_gains(model, servo, crossover_rad_s=2.5, phase_margin_deg=40.0)
    w = np.logspace(-2, 2.3, 4000)
    loop = (g.k_theta + g.k_q * 1j * w) * rigid_attitude_response(model, servo, 1j * w)
    frd = control.frd(loop, w)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(frd)
    assert wgc == pytest.approx(2.5, rel=2e-3)
    assert pm == pytest.approx(40.0, abs=0.2)


@pytest.mark.parametrize("t", [20.0, 72.0, 150.0])
def test_rigid_closed_loop_is_stable(t):
    # independent check: rational closed loop with a 5th-order Pade delay
    state = VEHICLE.at(t)
    m, s = state.pitch, state.servo
    g = design_gains(m, s, crossover_rad_s=2.5, phase_margin_deg=40.0)
    a1, a2, a3, a4 = m.tf_coefficients
    plant = control.tf([a1, a2], [1, a3, a4, 0])
    servo = control.tf([s.omega_n**2], [1, 2 * s.zeta * s.omega_n, s.omega_n**2])
    num, den = control.pade(s.delay_s, 5)
    ctrl = control.tf([g.k_q, g.k_theta], [1])
    cl = control.feedback(ctrl * servo * control.tf(num, den) * plant, 1)
    assert np.all(np.real(control.poles(cl)) < 0)
