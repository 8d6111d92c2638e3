# Absolute requirements every vibration-control design is judged by (issue 13).
# Every entry: value, unit (checked by the loader against the unit it expects) and
# source (where the number comes from, or why it was chosen where it is assumed).
# Margins are evaluated on the nominal frozen-time loop at every flight-time point of
# the vehicle table, loop broken at the actuator input (flv_ros.core.analysis).
name: flv-req-default
rigid:
  gain_margin_low_db:
    value: 6.0
    unit: dB
    source: >-
      Gain-reduction margin on the aerodynamic side (the loop of an aerodynamically
      unstable vehicle is conditionally stable: too little gain loses the vehicle).
      6 dB is the customary launch-vehicle rigid-body requirement (NASA SP-8036-era
      practice, also Greensite 1970 / Saturn V autopilot design criteria).
  gain_margin_high_db:
    value: 6.0
    unit: dB
    source: >-
      Gain-increase margin of the rigid loop, 6 dB (same practice as the low side).
  phase_margin_deg:
    value: 30.0
    unit: deg
    source: >-
      Rigid-body phase margin 30 deg (NASA SP-8036 practice: 30 deg rigid; the default
      autopilot is designed for 40 deg at its crossover, which leaves 10 deg for
      the vibration control).
  delay_margin_s:
    value: 0.04
    unit: s
    source: >-
      Assumed: twice the TVC transport delay of both vehicles (20 ms), i.e. the loop
      must survive the nominal delay doubled (computation + unmodelled servo lag).
flex:
  # one entry per bending mode (1, 2, 3).  stabilisation: gain, phase or either (what
  # the design is allowed to use).  Gain-stabilised: the loop gain around the mode stays
  # below 0 dB by at least attenuation_db.  Phase-stabilised: where the loop gain around
  # the mode exceeds 0 dB, the phase at each unit-gain crossing is at least
  # phase_margin_deg away from -180 deg (NASA SP-8036: 6 dB / 30-45 deg).
  - stabilisation:
      value: either
      unit: "-"
      source: >-
        mode 1 carries +12..+17 dB of loop gain with the rigid autopilot alone; either
        kind is admitted, the record states which one the design achieves
    attenuation_db: {value: 6.0, unit: dB, source: "NASA SP-8036 practice, 6 dB"}
    phase_margin_deg: {value: 30.0, unit: deg, source: "NASA SP-8036 practice, 30 deg"}
  - stabilisation: {value: either, unit: "-", source: "as mode 1"}
    attenuation_db: {value: 6.0, unit: dB, source: "NASA SP-8036 practice, 6 dB"}
    phase_margin_deg: {value: 30.0, unit: deg, source: "NASA SP-8036 practice, 30 deg"}
  - stabilisation: {value: either, unit: "-", source: "as mode 1"}
    attenuation_db: {value: 6.0, unit: dB, source: "NASA SP-8036 practice, 6 dB"}
    phase_margin_deg: {value: 30.0, unit: deg, source: "NASA SP-8036 practice, 30 deg"}
modal_damping_min:
  value: 0.004
  unit: "-"
  source: >-
    Assumed: no closed-loop pitch bending mode may end with less than 80 % of the
    structure's own first-mode damping (zeta = 0.005, Greensite benchmark): the control
    may not take damping away beyond the shift a gain-stabilising filter causes.
buffet:
  # Modal buffet force d_j (m/s^2 per unit generalized mass) as continuous-time white
  # noise of two-sided intensity W_j = W_ref_j (qbar / qbar_ref)^2, qbar = rho U0^2 / 2 of
  # the vehicle table at the flight time.  The loop discretises it exactly (Van Loan):
  # Q_d = int_0^dt e^{A s} E W E^T e^{A^T s} ds, so the H2 figures (RMS at the sample
  # instants) do not depend on the sample rate.
  intensity_ref:
    value: [8.0e-7, 8.0e-7, 8.0e-7]
    unit: (m/s^2)^2 s
    source: >-
      Assumed: the default scenario's modal excitation, 0.02 m/s^2 RMS white per tick at
      500 Hz, held over a tick: W = sigma^2 dt = 4e-4 * 2e-3 = 8e-7, at the max-q of the
      default vehicle.
  qbar_ref:
    value: 30000.0
    unit: Pa
    source: default vehicle near max-q (rho 0.235 kg/m^3, U0 520 m/s -> 31.8 kPa; 60 s -> 27.7 kPa)
  h2_q_T_max:
    value: 3.0e-4
    unit: rad/s
    source: >-
      Assumed: RMS of the INS rate q_T under the buffet at most 0.3 mrad/s, 3 dB under
      the default vehicle's own open-loop structural response at max-q (4.3e-4 rad/s at
      72 s, ref_h2_q_T of flv-ros analyze): the vibration control has to buy at least
      that much where the buffet is largest.
  h2_delta_max:
    value: 2.5e-4
    unit: rad
    source: >-
      Assumed: RMS deflection answering the buffet at most 0.25 mrad (0.014 deg), 1/350
      of the 5 deg deflection limit, so that the buffet answer never competes with the
      rigid control and the wind for deflection.
actuator:
  delta_rate_rms_fraction:
    value: 0.1
    unit: "-"
    source: >-
      Assumed: delta-dot RMS answering the buffet at most 10 % of the servo rate limit
      (3-sigma at 30 % leaves 70 % of the rate for the rigid control and the wind).
